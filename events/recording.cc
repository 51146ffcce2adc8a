#include "events/recording.h"

#include <cstring>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "events/recording_kinds.h"
#include "io/bayer.h"
#include "io/events_h5.h"
#include "io/mcap.h"

namespace evortho {

namespace fs = std::filesystem;

const char* RecordingKindName(RecordingKind kind) {
  switch (kind) {
    case RecordingKind::kSequenceFolder:
      return "sequence";
    case RecordingKind::kMcap:
      return "mcap";
    case RecordingKind::kRosBagFolder:
      return "ros2-bag";
    case RecordingKind::kM3edHdf5:
      return "m3ed-hdf5";
  }
  return "?";
}

const char* SensorRoleName(SensorRole role) {
  switch (role) {
    case SensorRole::kEvents:
      return "events";
    case SensorRole::kRgb:
      return "rgb";
    case SensorRole::kImu:
      return "imu";
    case SensorRole::kGnss:
      return "gnss";
    case SensorRole::kRange:
      return "range";
    case SensorRole::kTrigger:
      return "trigger";
  }
  return "?";
}

const std::vector<SensorRole>& AllSensorRoles() {
  static const std::vector<SensorRole> roles = {SensorRole::kEvents, SensorRole::kRgb,
                                                SensorRole::kImu,    SensorRole::kGnss,
                                                SensorRole::kRange,  SensorRole::kTrigger};
  return roles;
}

bool RecordingOptions::Check(std::string* error) const {
  for (const auto& [role, topic] : topics) {
    bool known = false;
    for (SensorRole r : AllSensorRoles()) known |= role == SensorRoleName(r);
    if (!known) {
      *error = "unknown topic role '" + role + "' (events, rgb, imu, gnss, range, trigger)";
      return false;
    }
    if (topic.empty()) {
      *error = "empty topic for role '" + role + "'";
      return false;
    }
  }
  try {
    bool detect = false;
    ParseBayerOption(bayer, &detect);
  } catch (const Error& e) {
    *error = "bayer must be auto, none, RG, BG, GR or GB (got '" + bayer + "')";
    return false;
  }
  return true;
}

namespace {

bool StartsWith(const std::string& path, const char* magic, size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string head(n, '\0');
  return in.read(&head[0], static_cast<std::streamsize>(n)) &&
         std::memcmp(head.data(), magic, n) == 0;
}

}  // namespace

RecordingKind DetectRecordingKind(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    // metadata.yaml makes a bag; else a folder with rgb/ is a sequence even
    // with a stray .mcap in it; else *.mcap splits (a recorder that died).
    if (fs::exists(fs::path(path) / "metadata.yaml", ec)) return RecordingKind::kRosBagFolder;
    if (fs::is_directory(fs::path(path) / "rgb", ec)) return RecordingKind::kSequenceFolder;
    return IsRosBagFolder(path) ? RecordingKind::kRosBagFolder : RecordingKind::kSequenceFolder;
  }
  if (!fs::exists(path, ec)) throw Error("no such file or folder", path);
  if (!fs::is_regular_file(path, ec)) throw Error("not a regular file or folder", path);
  if (StartsWith(path, "\x89MCAP0\r\n", 8)) return RecordingKind::kMcap;
  if (IsHdf5File(path)) return RecordingKind::kM3edHdf5;
  throw Error(
      "not a recording evortho reads (sequence folder, ROS 2 bag folder, .mcap or M3ED .h5)", path);
}

std::unique_ptr<Recording> OpenRecording(const std::string& path, const RecordingOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw Error("recording options: " + error, path);
  switch (DetectRecordingKind(path)) {
    case RecordingKind::kSequenceFolder:
      return OpenSequenceRecording(path, options);
    case RecordingKind::kMcap:
      return OpenBagRecording(path, options, RecordingKind::kMcap);
    case RecordingKind::kRosBagFolder:
      return OpenBagRecording(path, options, RecordingKind::kRosBagFolder);
    case RecordingKind::kM3edHdf5:
      // Throws naming the dataset at fault, or saying that a file without
      // camera frames is an event file (put it in a sequence folder).
      return OpenM3edRecording(path, options);
  }
  throw Error("unknown recording kind", path);
}

}  // namespace evortho
