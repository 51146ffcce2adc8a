// An M3ED-layout HDF5 file (io/m3ed.h) as a Recording: events, frames, IMU
// and calibration come from the file (M3ED is synchronised at recording
// time, so every stream is on the event clock already); GNSS from /ublox or
// --gnss, the camera chain from the file unless --calib overrides it.
#include <mutex>
#include <sstream>

#include "core/error.h"
#include "events/recording_kinds.h"
#include "io/m3ed.h"

namespace evortho {
namespace {

class M3edFileRecording : public Recording {
 public:
  M3edFileRecording(const std::string& path, const RecordingOptions& options)
      : path_(path), options_(options), file_(path) {
    if (file_.frame_group().empty()) {
      throw Error(
          "HDF5 file without camera frames (/ovc/rgb/data or /ovc/left/data): an event file, not a "
          "whole "
          "recording; put it in a sequence folder as events.h5",
          path, "/ovc");
    }
  }

  RecordingDescription Describe() override {
    std::lock_guard<std::mutex> lock(mutex_);
    RecordingDescription d;
    d.kind = RecordingKind::kM3edHdf5;
    d.path = path_;
    d.files = {path_};
    d.calibration_source = CalibrationSourceLocked();
    const std::vector<double> t = file_.FrameTimesS();
    d.streams.push_back({file_.frame_group() + "/data",
                         "frames " + std::to_string(file_.frame_width()) + "x" +
                             std::to_string(file_.frame_height()) + "x" +
                             std::to_string(file_.frame_channels()),
                         "rgb", static_cast<int64_t>(t.size()), t.empty() ? 0 : t.front(),
                         t.empty() ? 0 : t.back()});
    const std::vector<ImuRateSample> imu = file_.ReadImu();
    if (!imu.empty())
      d.streams.push_back({"/ovc/imu", "omega, accel", "imu", static_cast<int64_t>(imu.size()),
                           imu.front().t_s, imu.back().t_s});
    const std::vector<GnssSample> gnss = file_.ReadGnss();
    if (!gnss.empty())
      d.streams.push_back({"/ublox", "fix", "gnss", static_cast<int64_t>(gnss.size()),
                           gnss.front().t_s, gnss.back().t_s});
    const std::vector<RangeSample> range = file_.ReadRange();
    if (!range.empty())
      d.streams.push_back({"range", "range", "range", static_cast<int64_t>(range.size()),
                           range.front().t_s, range.back().t_s});
    std::istringstream lines(file_.Describe());
    for (std::string line; std::getline(lines, line);)
      if (!line.empty()) d.notes.push_back(line);
    return d;
  }

  std::string CalibrationSource() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return CalibrationSourceLocked();
  }

  std::vector<KalibrCamera> Cameras() override {
    if (!options_.calib_path.empty()) return ReadKalibrCamchain(options_.calib_path);
    std::lock_guard<std::mutex> lock(mutex_);
    if (!file_.has_calibration()) {
      throw Error("the file holds no calibration groups: give --calib camchain.yaml", path_,
                  "calib");
    }
    return file_.CameraChain();
  }

  std::vector<RecordingFrame> RgbFrames() override {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<RecordingFrame> frames;
    const std::vector<double> t = file_.FrameTimesS();
    for (size_t i = 0; i < t.size(); ++i)
      frames.push_back({t[i], file_.frame_group() + " #" + std::to_string(i)});
    return frames;
  }

  cv::Mat ReadRgb(size_t index) override {
    std::lock_guard<std::mutex> lock(mutex_);
    return file_.ReadFrame(index);
  }

  std::string GnssSource() override {
    if (!options_.gnss_path.empty()) return options_.gnss_path;
    return path_ + ":/ublox";
  }

  // --gnss first (as for sequence folders), else /ublox.
  std::vector<GnssSample> GnssTrack() override {
    std::vector<GnssSample> track;
    if (options_.gnss_path.empty()) {
      std::lock_guard<std::mutex> lock(mutex_);
      track = file_.ReadGnss();
    }
    if (!track.empty()) return track;
    if (options_.gnss_path.empty()) {
      throw Error(
          "no /ublox group (M3ED writes no GNSS): give --gnss track.csv (t in seconds on the "
          "file's clock)",
          path_, "/ublox");
    }
    const GnssFile f = ReadGnssFile(options_.gnss_path);
    if (f.kind != GnssFile::Kind::kTrack)
      throw Error("expected a GNSS track with column t", options_.gnss_path, "t");
    return f.track;
  }

  std::vector<ImuRateSample> Imu() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return file_.ReadImu();
  }

  std::vector<RangeSample> Range() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return file_.ReadRange();
  }

  std::unique_ptr<EventReader> OpenEvents() override {
    std::lock_guard<std::mutex> lock(mutex_);
    return file_.OpenEvents();
  }

 private:
  std::string CalibrationSourceLocked() {
    if (!options_.calib_path.empty()) return options_.calib_path;
    return file_.has_calibration() ? path_ + " (calib groups)" : "";
  }

  std::string path_;
  RecordingOptions options_;
  std::mutex mutex_;
  M3edRecording file_;
};

}  // namespace

std::unique_ptr<Recording> OpenM3edRecording(const std::string& path,
                                             const RecordingOptions& options) {
  return std::make_unique<M3edFileRecording>(path, options);
}

bool IsM3edRecordingFile(const std::string& path) { return HasM3edFrames(path); }

}  // namespace evortho
