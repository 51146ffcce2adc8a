// Test/benchmark helper (not shipped): writes a simulated sensor-sequence
// folder as the reference rig would record it, a ROS 2 bag in MCAP with the
// EvMAPPER topics: EVT3 EventPacket packets (EXT_TRIGGER pulses inside),
// CompressedImage PNG frames (optionally raw Bayer), Imu, NavSatFix with
// covariance, Range and the trigger topic (std_msgs/Header), every stamp on
// a host clock t_host = (1 + drift) t + offset.
#pragma once

#include <string>

#include "tests/io/mcap_writer.h"

namespace evortho::testing {

struct SequenceBagOptions {
  McapWriterOptions mcap;
  // 1: a single .mcap file at the path; > 1: a rosbag2 folder of splits.
  int splits = 1;
  double host_offset_s = 1.7e9;
  double host_drift_ppm = 0;
  // Trigger topic with the host stamps of the sync pulses.
  bool trigger_topic = true;
  // RGB frames as single-channel mosaics with this top-left 2x2 pattern
  // ("RG", "BG", "GR", "GB"), or "" for colour PNGs.
  std::string bayer;
  // Event packet length, seconds.
  double packet_s = 0.002;
  // Also publish topics the reader does not know (e.g. /flir/meta).
  bool unknown_topic = true;
};

// Returns the number of events written.
int64_t WriteSequenceAsBag(const std::string& seq_dir, const std::string& out_path,
                           const SequenceBagOptions& options = {});

}  // namespace evortho::testing
