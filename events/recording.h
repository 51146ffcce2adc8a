// A flight recording as `evortho prepare` and `evortho inspect` see it,
// whatever it came in (issue 14):
//   - a sensor-sequence folder (docs/formats.md: events.h5|raw, rgb/, CSVs),
//   - a ROS 2 bag: one `.mcap` file or a folder with metadata.yaml + splits,
//   - an M3ED-layout HDF5 file (events, camera frames, IMU, calib inside).
// Every stream is returned on ONE clock, the event camera's (seconds; events
// in microseconds), so the prepare stages never see a format. Bags are
// aligned from their sync pulses (trigger topic against the EXT_TRIGGER
// events of the event stream) unless `sync` is off, which trusts the stamps.
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/event_reader.h"
#include "io/gnss.h"
#include "io/kalibr.h"
#include "io/sensor_samples.h"

namespace evortho {

enum class RecordingKind { kSequenceFolder, kMcap, kRosBagFolder, kM3edHdf5 };
const char* RecordingKindName(RecordingKind kind);  // "sequence", "mcap", ...

// Sensor roles of a recording; bag topics are chosen per role.
enum class SensorRole { kEvents, kRgb, kImu, kGnss, kRange, kTrigger };
const char* SensorRoleName(SensorRole role);  // "events", "rgb", ...
const std::vector<SensorRole>& AllSensorRoles();

struct RecordingOptions {
  // Kalibr camchain (cam0 = event camera, cam1 = RGB with T_cn_cnm1);
  // overrides the calibration inside the recording. Required for bags.
  std::string calib_path;
  // GNSS track file (docs/formats.md form a) for recordings without GNSS.
  std::string gnss_path;
  // Bag topics per role ("events" -> "/my/events"); unset roles use the
  // reference rig's topic, else the single topic of the right type.
  std::map<std::string, std::string> topics;
  // Single-channel frames of a colour camera: "auto" (detect the mosaic and
  // its pattern), "none", or the pattern "RG", "BG", "GR", "GB" (io/bayer.h).
  std::string bayer = "auto";
  // Align host stamps to the event clock from sync pulses; false trusts
  // the stamps (event sensor time placed by the packet header stamps).
  bool sync = true;
  bool Check(std::string* error) const;
};

// One RGB frame of the recording.
struct RecordingFrame {
  double t_s = 0;    // common clock
  std::string name;  // for messages: file name or "topic #n"
};

// A topic/dataset of the recording and what became of it.
struct RecordingStream {
  std::string name;  // topic or dataset or file
  std::string type;  // ROS type, dataset kind, "csv", ...
  std::string role;  // SensorRoleName, or "" when not used
  int64_t messages = 0;
  double t_first_s = 0;  // on the stream's own clock
  double t_last_s = 0;
  bool supported = true;  // false: type unknown, skipped
};

struct RecordingDescription {
  RecordingKind kind = RecordingKind::kSequenceFolder;
  std::string path;
  std::vector<std::string> files;  // data files read (bag splits, ...)
  std::vector<RecordingStream> streams;
  std::string calibration_source;  // where the camera chain came from
  std::vector<std::string> notes;  // sync, Bayer decision, truncation, ...
};

class Recording {
 public:
  virtual ~Recording() = default;
  virtual RecordingDescription Describe() = 0;
  // cam0 = event camera, cam1 = RGB camera with cn_from_cnm1.
  virtual std::vector<KalibrCamera> Cameras() = 0;
  // Name of the file the cameras came from, for error messages.
  virtual std::string CalibrationSource() = 0;
  virtual std::vector<RecordingFrame> RgbFrames() = 0;
  // Frame `index` of RgbFrames(): BGR or gray, 8 or 16 bit, demosaiced.
  // Safe to call from several threads.
  virtual cv::Mat ReadRgb(size_t index) = 0;
  // GNSS track (kind kTrack). Throws naming the recording when it has none.
  virtual std::vector<GnssSample> GnssTrack() = 0;
  virtual std::string GnssSource() = 0;
  // Empty when the recording has no such sensor.
  virtual std::vector<ImuRateSample> Imu() = 0;
  virtual std::vector<RangeSample> Range() = 0;
  virtual std::unique_ptr<EventReader> OpenEvents() = 0;
};

// Opens a recording by content: a folder with metadata.yaml (bag), a folder
// with rgb/ (sequence), a folder of *.mcap splits (bag without metadata), a
// file starting with the MCAP magic, or an HDF5 file (M3ED: it must hold
// camera frames under /ovc). Throws evortho::Error naming the path.
std::unique_ptr<Recording> OpenRecording(const std::string& path,
                                         const RecordingOptions& options = {});

// True for an HDF5 file that holds a whole M3ED recording (camera frames
// under /ovc), not only an event stream.
bool IsM3edRecordingFile(const std::string& path);

// What OpenRecording would make of `path`, without reading it.
RecordingKind DetectRecordingKind(const std::string& path);

}  // namespace evortho
