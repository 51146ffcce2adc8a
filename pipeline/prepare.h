// `evortho prepare`: a sensor-sequence folder (docs/formats.md) to frames
// folders that `evortho build` takes unchanged (issue 6, stages 1-7):
//   1. rotation filter (IMU), 2. altitude filter (range finder, GNSS
//   fallback), 3. one frame every `spacing` m of GNSS track at RGB frame
//   times, 4. event-frame reconstruction at each kept time, undistorted into
//   a pinhole event camera, 5. RGB remapped into that camera through the
//   ground-plane homography at the measured range, 6. fusion, 7. output:
//   OUT/rgb/, OUT/events/, OUT/fused_<method>/ (each: NNNNNN.png,
//   frames.csv `file,t`, camera.yaml Kalibr, geo.csv
//   `file,lat,lon,alt,h_acc,v_acc`) and OUT/prepare.json.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "events/fusion.h"
#include "events/motion_filters.h"
#include "events/reconstruction.h"
#include "events/recording.h"

namespace evortho {

struct PrepareOptions {
  // How the recording is opened (calibration, GNSS file, topics, Bayer, sync).
  RecordingOptions recording;
  RotationFilterOptions rotation;
  AltitudeFilterOptions altitude;
  DownsampleOptions downsample;
  ReconstructionOptions reconstruction;
  FusionOptions fusion;
  // Fusion methods to write (FusionMethodNames()); empty = none.
  std::vector<std::string> fusion_methods = {"brovey", "esri", "mean", "gsa", "glp", "quality"};
  // Skip stages (GLOMAP style) — e.g. to keep every RGB frame.
  bool skip_rotation_filter = false;
  bool skip_altitude_filter = false;
  bool skip_downsampling = false;
  // Move each event to the camera orientation at its frame time with the
  // integrated gyro before reconstruction (events/motion_compensation.h).
  // Without imu.csv the events are left as they are, with a warning.
  bool rotation_compensation = true;
  // Centred averaging window of the gyro rates used by the compensation (s):
  // IMU-mount vibration must not be warped into the events.
  double gyro_smoothing_s = 0.1;
  // hpf/hpf2: run the filter on speed-normalised time (MotionClock), the
  // rate clamped to [min_time_rate, 1/min_time_rate] of the median speed of
  // the kept frames; slow frames read up to 1/min_time_rate times longer.
  bool speed_normalised_time = true;
  double min_time_rate = 0.25;
  // Half-width of the window of range readings whose median gives the
  // ground distance for the RGB remap (s).
  double range_median_s = 0.1;
  // Sigma of the range written per frame (frames.csv range_sigma, used by
  // build as a prior on the camera-to-ground distance): the spread of the
  // readings in the window over sqrt(n), the vertical speed times this
  // latency allowance (the range finder is not hardware-synchronised), and
  // this floor (sensor accuracy, the beam hitting another spot than the
  // optical axis sees), added in quadrature.
  double range_latency_allowance_s = 0.05;
  double range_sigma_floor_m = 0.05;
  // Keep at most this many frames after downsampling (0 = all), for quick
  // looks and tests.
  int max_frames = 0;
  // Invalid events in the recording (outside the sensor, polarity not 0/1)
  // are an error instead of being dropped with a warning.
  bool strict = false;
  bool Check(std::string* error) const;
};

struct PrepareSummary {
  int rgb_frames = 0;  // candidates (rows of rgb/frames.csv)
  int kept = 0;
  // Dropped frames per reason: "no_gnss", "no_events", "rotation",
  // "altitude", "spacing", "max_frames".
  std::map<std::string, int> dropped;
  int64_t events_read = 0;
  int64_t events_out_of_sensor = 0;  // x/y outside the sensor, ignored
  int64_t events_bad_polarity = 0;   // polarity other than 0/1, ignored
  // Rotation compensation: frames compensated, events warped out of the
  // sensor (dropped), median over frames of the largest rotation removed.
  int frames_rotation_compensated = 0;
  int64_t events_compensated_out = 0;
  double median_compensated_rotation_deg = 0;
  double flight_duration_s = 0;           // last - first RGB frame time
  std::map<std::string, double> seconds;  // per stage
  double total_seconds = 0;
  std::vector<std::string> folders;  // written frames folders (absolute)
  std::string BriefReport() const;
};

// Runs the pipeline on a recording. Throws evortho::Error naming the file
// and field for missing or inconsistent inputs; outputs are written
// atomically per file, and the output folders a failed or cancelled run
// created are removed again.
PrepareSummary Prepare(const PrepareOptions& options, Recording& recording,
                       const std::string& out_dir);
// Opens `recording_path` (any kind OpenRecording reads) with
// options.recording, then runs the pipeline.
PrepareSummary Prepare(const PrepareOptions& options, const std::string& recording_path,
                       const std::string& out_dir);

}  // namespace evortho
