// Connected components of a model's images through its tracks: two images
// are connected when a track observes both. Used to find the secondary
// blocks of a model (a transit leg that matched only itself) before and
// after the bundle-adjustment rounds.
#pragma once

#include <vector>

#include "sfm/triangulate_tracks.h"

namespace evortho {

// Components of the images flagged in `member` (num_images flags), largest
// first. triangulated: only the kept observations of valid tracks connect;
// otherwise every observation of every track.
std::vector<std::vector<int>> TrackComponents(const TrackModel& model, int num_images,
                                              const std::vector<char>& member, bool triangulated);

}  // namespace evortho
