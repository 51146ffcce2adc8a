// The problem builder of BundleAdjust (sfm/bundle_adjustment.h), in named
// parts: parameter blocks, reprojection residuals (images and ground
// control points), pose priors (GNSS, optical axis, gauge), GNSS bias knots,
// intrinsics, and the camera-to-ground priors (sfm/height_priors_internal.h).
// BundleAdjust builds the problem from them, solves it and writes the
// blocks back. Internal to evortho_sfm (not installed): it names Ceres.
#pragma once

#include <array>
#include <map>
#include <set>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"

namespace ceres {
class Problem;
}

namespace evortho {

// Parameter blocks and bookkeeping of one adjustment.
struct BundleProblem {
  std::vector<std::array<double, 4>> q_cw;          // cam_from_world quaternions (w, x, y, z)
  std::vector<Eigen::Vector3d> centers;             // camera centres in the world
  std::map<int, std::array<double, 5>> intrinsics;  // f, cx, cy, k1, k2 per camera
  std::vector<int> active_obs_count;  // per scene point: observations in active images
  std::vector<char> image_used;       // images with a reprojection residual
  std::set<int> cameras_used;
  std::vector<Eigen::Vector3d> gcp_xyz;  // per control point
  // GNSS bias b(t): knots every gnss_bias_knot_s from t_first; the
  // coefficients of the scale the bias takes up (BiasScaleCoefficients).
  std::vector<Eigen::Vector3d> bias_knots, bias_scale_c;
  double t_first = 0;
  double relative_altitude_offset = 0;
  std::vector<std::vector<int>> ground_points;  // sfm/height_priors_internal.h
  double initial_sq = 0;                        // sum of squared initial reprojection errors (px^2)
  int num_residuals = 0;                        // reprojection residuals of the images
};

// Blocks from the scene's current poses and cameras (a camera without
// distortion becomes radtan when distortion is refined); counts the active
// observations of every point.
void InitBundleBlocks(const BundleAdjustmentOptions& options,
                      const std::vector<BaObservation>& observations,
                      const std::vector<char>& image_active, Scene* scene, BundleProblem* bp);

// One robust residual per observation of an active image on a point with
// >= 2 such observations; marks the images and cameras used.
void AddReprojectionResiduals(const BundleAdjustmentOptions& options,
                              const std::vector<BaObservation>& observations,
                              const std::vector<char>& image_active, Scene* scene,
                              BundleProblem* bp, ceres::Problem* problem);

// Ground control points (not checkpoints) seen by used images: their
// observations without a robust loss and a position prior each. Returns
// how many took part.
int AddControlPoints(const Scene& scene, BundleProblem* bp, ceres::Problem* problem);

// The knots of a time-correlated GNSS bias over the time span of the used,
// timed images with GNSS (when most carry a time): a prior on the first, a
// first-order Gauss-Markov step between consecutive ones and, with fewer
// than 3 control points, the constraint that the bias takes up no scale.
// Nothing when the bias model is off or the poses are held.
void AddGnssBiasKnots(const BundleAdjustmentOptions& options, const Scene& scene,
                      int num_control_points, BundleProblem* bp, ceres::Problem* problem);

// Coefficients c_k of the bias knots whose sum c_k . b_k is the mean radial
// bias of the timed fixes over their mean radius (a scale); empty when
// there are too few fixes.
std::vector<Eigen::Vector3d> BiasScaleCoefficients(const BundleAdjustmentOptions& options,
                                                   const Scene& scene,
                                                   const std::vector<char>& image_used,
                                                   double t_first, size_t num_knots);

// Per used image: the quaternion manifold; held poses, or an optical-axis
// prior where asked and a GNSS position prior (with the bias knots when
// there are some and the image has a time), or without any GNSS the weak
// gauge prior at the current centre. Returns the number of GNSS priors.
int AddPosePriors(const BundleAdjustmentOptions& options, const Scene& scene, BundleProblem* bp,
                  ceres::Problem* problem);

// Per used camera: held parts (focal and distortion of calibrated cameras,
// the principal point unless asked) as a subset manifold or a constant
// block, priors against `camera_priors` (else the current values) on the rest.
void AddIntrinsics(const BundleAdjustmentOptions& options,
                   const std::map<int, Camera>& camera_priors, const Scene& scene,
                   BundleProblem* bp, ceres::Problem* problem);

}  // namespace evortho
