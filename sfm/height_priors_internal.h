// Camera-to-ground priors of the bundle adjustment (issue 15): range finder,
// DJI RelativeAltitude and a known ground height. GNSS fixes the scale only
// through the horizontal layout of the fixes, so a consumer receiver's
// metres of noise over a short block leave the scale loose by percent; a
// distance from the camera to the ground it sees is a length the images
// measure in model units, so it fixes the scale directly.
//
// "The ground under a camera" is the mean of the sparse points the camera
// sees nearest its principal point (BundleAdjustmentOptions::
// ground_points_per_image within ground_point_radius of the diagonal), so
// the prior follows terrain and roofs as the points do. Internal to
// evortho_sfm (called by BundleAdjust).
#pragma once

#include <array>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"

namespace ceres {
class Problem;
}

namespace evortho {

// The points under each image: up to `per_image` point indices whose
// observations in that image lie nearest its principal point, within
// `radius` x the image diagonal (empty when fewer than 3). Only points
// with point_used[p] != 0 and images with image_used[i] != 0 count.
std::vector<std::vector<int>> GroundPointsUnderImages(
    const Scene& scene, const std::vector<BaObservation>& observations,
    const std::vector<char>& image_used, const std::vector<char>& point_used, int per_image,
    double radius);

// Parameter blocks the priors act on (owned by BundleAdjust).
struct HeightPriorBlocks {
  std::vector<std::array<double, 4>>* q_cw = nullptr;  // cam_from_world quaternions (w, x, y, z)
  std::vector<Eigen::Vector3d>* centers = nullptr;     // camera centres in the world
  double* relative_altitude_offset = nullptr;          // one scalar
};

struct HeightPriorCounts {
  int range = 0;
  int relative_altitude = 0;
  int ground_up = 0;
};

// Adds the priors the options and the scene's images call for.
HeightPriorCounts AddHeightPriors(const BundleAdjustmentOptions& options,
                                  const std::vector<std::vector<int>>& ground_points, Scene* scene,
                                  const HeightPriorBlocks& blocks, ceres::Problem* problem);

// RMS over ranged images of (mean depth of the ground points - range), m,
// with the scene's current values; 0 without ranges.
double RangeResidualRms(const Scene& scene, const std::vector<std::vector<int>>& ground_points);

}  // namespace evortho
