#include "sfm/level_components.h"

#include <map>
#include <string>

#include "core/logging.h"
#include "sfm/leveling.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

}  // namespace

LevelComponentsSummary LevelComponents(const std::vector<std::vector<int>>& components,
                                       double resolvable_spread_m, TrackModel* model,
                                       Scene* work_scene, std::vector<char>* registered_flags,
                                       RegistrationLog* log_out) {
  LevelComponentsSummary summary;
  if (components.size() < 2) return summary;
  const std::vector<Track>& tracks = model->tracks;
  std::vector<TrackState>& states = model->states;
  Scene& work = *work_scene;
  std::vector<char>& registered = *registered_flags;
  RegistrationLog& log = *log_out;
  std::map<int, int> component_of;
  for (size_t c = 0; c < components.size(); ++c)
    for (int i : components[c]) component_of[i] = static_cast<int>(c);
  std::vector<std::vector<Eigen::Vector3d*>> component_points(components.size());
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (!states[t].valid) continue;
    for (size_t k = 0; k < tracks[t].size(); ++k)
      if (states[t].kept[k] && registered[tracks[t][k].image_idx]) {
        component_points[component_of[tracks[t][k].image_idx]].push_back(&states[t].xyz);
        break;
      }
  }
  for (size_t c = 1; c < components.size(); ++c) {
    const auto& members = components[c];
    std::vector<Rigid3d*> poses;
    for (int i : members) poses.push_back(&work.images[i].cam_from_world);
    const ComponentLevelingSummary cl =
        LevelComponentAboutAxis(poses, component_points[c], resolvable_spread_m, 30);
    const std::string names = Str() << work.images[members.front()].name << " .. "
                                    << work.images[members.back()].name;
    if (cl.applied) {
      ++summary.num_levelled;
      LogInfo(kStage, Str() << "component of " << members.size() << " images (" << names << ", "
                            << cl.num_points << " points, centres " << cl.across_spread_m
                            << " m across their line): rolled " << cl.rotation_deg
                            << " deg about the line to level its ground");
    } else if (cl.outcome == ComponentLevelingOutcome::kTooFewPoints ||
               cl.outcome == ComponentLevelingOutcome::kNoGroundPlane) {
      ++summary.num_dropped;
      for (int i : members) {
        registered[i] = 0;
        log.Decide(i, UnregisteredReason::kComponentDropped,
                   "roll about its line free, " + cl.reason);
      }
      LogWarning(kStage, Str() << "component of " << members.size() << " images (" << names
                               << ") dropped: its roll about its line is free and " << cl.reason);
    }
  }
  return summary;
}

}  // namespace evortho
