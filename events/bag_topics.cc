#include "events/bag_topics.h"

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

const char* DefaultBagTopic(SensorRole role) {
  switch (role) {
    case SensorRole::kEvents:
      return "/event_camera/events";
    case SensorRole::kRgb:
      return "/flir/image_raw/compressed";
    case SensorRole::kImu:
      return "/VN100T/imu";
    case SensorRole::kGnss:
      return "/ublox/fix";
    case SensorRole::kRange:
      return "/sf000/range";
    case SensorRole::kTrigger:
      return "/event_camera/trigger";
  }
  return "";
}

bool TopicFitsRole(RosType type, SensorRole role) {
  switch (role) {
    case SensorRole::kEvents:
      return type == RosType::kEventPacket;
    case SensorRole::kRgb:
      return type == RosType::kCompressedImage || type == RosType::kImage;
    case SensorRole::kImu:
      return type == RosType::kImu;
    case SensorRole::kGnss:
      return type == RosType::kNavSatFix;
    case SensorRole::kRange:
      return type == RosType::kRange;
    case SensorRole::kTrigger:
      return type == RosType::kHeader;
  }
  return false;
}

namespace {

std::string Candidates(const std::vector<const BagTopic*>& list) {
  std::string s;
  for (const BagTopic* t : list) s += (s.empty() ? "" : ", ") + t->name + " (" + t->type + ")";
  return s;
}

}  // namespace

std::map<SensorRole, std::string> ChooseBagTopics(
    const std::vector<BagTopic>& topics, const std::map<std::string, std::string>& overrides,
    const std::string& path) {
  std::map<SensorRole, std::string> chosen;
  for (SensorRole role : AllSensorRoles()) {
    const std::string role_name = SensorRoleName(role);
    std::vector<const BagTopic*> fit;
    const BagTopic* by_default = nullptr;
    for (const BagTopic& t : topics) {
      if (!TopicFitsRole(t.ros_type, role)) continue;
      fit.push_back(&t);
      if (t.name == DefaultBagTopic(role)) by_default = &t;
    }
    const auto o = overrides.find(role_name);
    if (o != overrides.end()) {
      const BagTopic* named = nullptr;
      for (const BagTopic& t : topics)
        if (t.name == o->second) named = &t;
      if (!named) {
        throw Error("--topic " + role_name + "=" + o->second +
                        ": no such topic; topics of a fitting type: " +
                        (fit.empty() ? std::string("none") : Candidates(fit)),
                    path);
      }
      if (!TopicFitsRole(named->ros_type, role)) {
        throw Error("--topic " + role_name + "=" + o->second + ": type " + named->type +
                        " cannot serve as " + role_name,
                    path);
      }
      chosen[role] = named->name;
    } else if (by_default) {
      chosen[role] = by_default->name;
    } else if (fit.size() == 1) {
      chosen[role] = fit[0]->name;
      LogInfo("prepare", Str() << role_name << ": topic " << fit[0]->name << " (the only "
                               << fit[0]->type << ")");
    } else if (fit.size() > 1) {
      throw Error("several topics could be the " + role_name + " stream: " + Candidates(fit) +
                      "; choose with --topic " + role_name + "=NAME",
                  path);
    }
  }
  for (SensorRole role : {SensorRole::kEvents, SensorRole::kRgb}) {
    if (!chosen.count(role)) {
      throw Error(std::string("no ") + SensorRoleName(role) + " topic in the bag (expected " +
                      DefaultBagTopic(role) + " or any topic of a fitting type; --topic " +
                      SensorRoleName(role) + "=NAME)",
                  path);
    }
  }
  return chosen;
}

}  // namespace evortho
