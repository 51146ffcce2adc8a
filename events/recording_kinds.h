// The Recording implementations behind OpenRecording (events/recording.h),
// one file each: sequence_recording.cc, bag_recording.cc, m3ed_recording.cc.
#pragma once

#include <memory>
#include <string>

#include "events/recording.h"

namespace evortho {

// A sensor-sequence folder (docs/formats.md), streams already on one clock.
std::unique_ptr<Recording> OpenSequenceRecording(const std::string& dir,
                                                 const RecordingOptions& options);

// A ROS 2 bag: one .mcap file (kMcap) or a rosbag2 folder (kRosBagFolder).
std::unique_ptr<Recording> OpenBagRecording(const std::string& path,
                                            const RecordingOptions& options, RecordingKind kind);

// An M3ED-layout HDF5 file with camera frames under /ovc.
std::unique_ptr<Recording> OpenM3edRecording(const std::string& path,
                                             const RecordingOptions& options);

}  // namespace evortho
