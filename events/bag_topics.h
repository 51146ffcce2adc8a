// Which bag topic plays which sensor role (issue 14 item 4): the reference
// rig's topic names by default, a --topic override, else the single topic of
// the right message type.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "events/recording.h"
#include "io/ros2_messages.h"

namespace evortho {

struct BagTopic {
  std::string name;
  std::string type;  // schema name, e.g. "sensor_msgs/msg/Imu"
  RosType ros_type = RosType::kUnknown;
  int64_t messages = 0;
  double t_first_s = 0;  // log times
  double t_last_s = 0;
};

// The reference rig's topic for a role (EvMAPPER: /event_camera/events, ...).
const char* DefaultBagTopic(SensorRole role);

// True when messages of `type` can serve `role`.
bool TopicFitsRole(RosType type, SensorRole role);

// Topic per role. Throws evortho::Error naming `path` when an override names
// a missing topic or one of the wrong type, when several topics could serve
// a role without a default (listing them), or when events or RGB are absent.
std::map<SensorRole, std::string> ChooseBagTopics(
    const std::vector<BagTopic>& topics, const std::map<std::string, std::string>& overrides,
    const std::string& path);

}  // namespace evortho
