// Poses for images SfM could not register, from their registered
// neighbours in time: the image's own GNSS position shifted like the
// nearest registered image on the same leg, and that image's attitude
// unless one is given. A direct pose estimated from weak image motion can
// be 30 deg and 2 m off, and the frame still goes into the mosaic.
#pragma once

#include <vector>

#include "core/scene.h"

namespace evortho {

// For every image that is not `registered` and has GNSS and a time: the
// registered image nearest in time within `max_gap_s` on the same leg (the
// image lies within 30 deg of that image's line of travel; across a turn the
// heading differs), else -1. -1 for registered images.
std::vector<int> NearestRegisteredNeighbours(const Scene& scene,
                                             const std::vector<char>& registered, double max_gap_s);

// The pose of image i from its neighbour j in `work` (the model): i's GNSS
// position plus j's offset from its GNSS, j's rotation or `own_rotation`.
Rigid3d PoseFromNeighbour(const Scene& work, int i, int j, const Eigen::Quaterniond* own_rotation);

// Sets scene->images[i] (PoseSource::kNeighbour) for every unregistered
// image with a neighbour; keeps the rotation of images whose given attitude
// may be used (`use_given_attitude[i]`, with a given attitude and a pose;
// not one the images contradicted). Returns how many were posed.
int PoseUnregisteredFromNeighbours(const Scene& work, const std::vector<char>& registered,
                                   double max_gap_s, const std::vector<char>& use_given_attitude,
                                   Scene* scene);

// SfM stage 7: PoseUnregisteredFromNeighbours on the caller's scene after
// the model is committed (nothing when max_gap_s <= 0). An image keeps its
// own given attitude when given attitudes are used and the images did not
// contradict it: it was not placed by the layout, or its attitude is
// `trusted` (GivenAttitudeSummary::trusted). Returns how many were posed.
int PoseFromNeighbours(double max_gap_s, bool use_given_attitudes, const Scene& work,
                       const std::vector<char>& registered, const std::vector<char>& placed,
                       const std::vector<char>& trusted, Scene* scene);

}  // namespace evortho
