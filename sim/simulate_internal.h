// The named steps of Simulate (sim/simulator.cc), each in the file that
// says what it writes, shared by them and their tests. Not a stable
// interface (not installed).
#pragma once

#include <cstdio>
#include <fstream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "core/error.h"
#include "io/image_io.h"
#include "sim/sensors.h"
#include "sim/simulator.h"

namespace evortho::sim_internal {

// A text file written to a temporary name and renamed by Commit().
class AtomicText {
 public:
  explicit AtomicText(std::string path)
      : path_(std::move(path)), tmp_(TemporaryPathFor(path_)), out_(tmp_) {
    if (!out_) throw Error("cannot write file", path_);
  }
  ~AtomicText() {
    if (!committed_) {
      out_.close();
      std::remove(tmp_.c_str());
    }
  }
  std::ofstream& out() { return out_; }
  void Commit() {
    out_.close();
    if (!out_) throw Error("write failed", path_);
    CommitTemporary(tmp_, path_);
    committed_ = true;
  }

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

// "000042.png".
std::string FrameName(int k);
// 8-bit sRGB gray of a linear luminance image.
cv::Mat LinearToSrgb8(const cv::Mat& lum);

// RGB frame times (mid exposure, s): every 1 / rgb_rate_hz from half a
// period on, while the longest exposure still fits in the flight
// (sim/simulate_rgb_frames.cc).
std::vector<double> RgbFrameTimes(const SimulatorOptions& o, double duration_s);

// rgb/NNNNNN.png and rgb/frames.csv, truth/cam0/ and truth/poses.csv, with
// auto exposure and motion blur; returns the exposure of every frame (the
// rgb_exposures array of meta.json).
nlohmann::json WriteRgbFrames(const SimulatorOptions& o, const SimScene& scene,
                              const std::vector<double>& frame_t, const std::string& out_dir);

// The sensor clocks: events (the synchronised reference), rgb and imu with
// their own offset, drift and jitter (sim/simulate_sync_files.cc).
std::vector<SimClock> SimulateClocks(const SimulatorOptions& o);
// sync/<sensor>.csv and truth/clocks.yaml.
void WriteSyncFiles(const SimulatorOptions& o, const std::vector<SimSyncRecord>& sync,
                    const std::string& out_dir);

// Event windows [t0, t1) around every `every`-th frame, merged when they
// overlap; or the whole flight (sim/simulate_event_stream.cc).
std::vector<std::pair<double, double>> EventWindows(const SimulatorOptions& o,
                                                    const std::vector<double>& frame_t,
                                                    double duration);
// Time of the event-count preview: the frame nearest the middle of the
// first survey line among those with an event window; -1 = no frame.
double PreviewTime(const SimulatorOptions& o, const SimFlight& flight,
                   const std::vector<double>& frame_t);
// events.h5 with the sync pulses as triggers (events.raw with write_raw),
// truth/event_count.png; fills summary->events, event_time_s, event_renders.
void WriteEventStream(const SimulatorOptions& o, const SimScene& scene,
                      const std::vector<SimSyncRecord>& sync, const std::vector<double>& frame_t,
                      const std::string& out_dir, SimulateSummary* summary);

// imu.csv, gnss.csv (WGS84) and range.csv; fills the sample counts of
// `summary` (sim/simulate_sensor_logs.cc).
void WriteSensorLogs(const SimulatorOptions& o, const SimScene& scene, const std::string& out_dir,
                     SimulateSummary* summary);

// truth/world.tif (and truth/dsm.tif with buildings) over the covered area
// (sim/simulate_truth_rasters.cc).
void WriteTruthRasters(const SimulatorOptions& o, const SimScene& scene,
                       const std::string& out_dir);

}  // namespace evortho::sim_internal
