// SfM stage 7: secondary components of the final model whose centres lie
// on a line (a transit leg that matched only itself) have a roll about that
// line that GNSS leaves free; the weak axis prior of the rounds kept them
// near their initial tilt (sfm/strip_priors.h). Each is levelled about its
// line (sfm/leveling.h, LevelComponentAboutAxis), or dropped when its roll
// is free and cannot be levelled (too few points, no ground plane). The
// largest component is left to the pipeline's LevelToGround.
#pragma once

#include <vector>

#include "core/scene.h"
#include "sfm/registration_report.h"
#include "sfm/triangulate_tracks.h"

namespace evortho {

struct LevelComponentsSummary {
  int num_levelled = 0;
  int num_dropped = 0;  // components unregistered
};

// `components`: the registered images by component, largest first
// (sfm/track_components.h, triangulated). Rolls the poses of each levelled
// component and its points (model->states) in `work`; unregisters the
// images of a dropped one (reason kComponentDropped in `log`).
LevelComponentsSummary LevelComponents(const std::vector<std::vector<int>>& components,
                                       double resolvable_spread_m, TrackModel* model, Scene* work,
                                       std::vector<char>* registered, RegistrationLog* log);

}  // namespace evortho
