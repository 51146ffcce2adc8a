// Image motion for direct georeferencing from structure from motion's own
// verified matches: the time-neighbour pairs (ImageMotionPairs) that SfM
// matched give their similarity from the inlier keypoints, so SfM mode does
// not run the direct pass's ORB detection and matching (issue 20).
#pragma once

#include <vector>

#include "core/scene.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/features.h"
#include "sfm/matching.h"

namespace evortho {

// The similarity of every pair of ImageMotionPairs(options, scene) that has
// a verified geometry in `geometries` (either order), fitted to its inlier
// keypoints undistorted by the image's camera (DirectPairMotion); pairs
// without one, or whose fit fails (FitPairMotion), are left out. In the
// order of ImageMotionPairs.
std::vector<DirectPairMotion> PairMotionsFromMatches(
    const DirectGeorefOptions& options, const Scene& scene,
    const std::vector<ImageFeatures>& features, const std::vector<TwoViewGeometry>& geometries);

}  // namespace evortho
