// Stage 6 of SfM: bundle adjustment with GNSS position priors in Ceres.
//
// Triggs et al., "Bundle Adjustment - A Modern Synthesis", 1999. Residuals:
//  - reprojection of each observation (robust loss, pixels);
//  - a position prior per camera, (C - C_gnss) / sigma per axis, sigma from
//    the receiver's accuracy (GnssPrior::sigma_m) else `gnss_sigma_m`
//    (3 m like OpenDroneMap);
//  - priors on the shared intrinsics (focal, principal point, k1, k2)
//    against their initial values: nadir flights at constant height are
//    nearly planar and cannot separate focal length from altitude.
// Poses are parameterised as the cam_from_world rotation (unit quaternion)
// and the camera centre in the world, so position priors act directly.
// Solver: SPARSE_SCHUR with SuiteSparse by default.
#pragma once

#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"

namespace evortho {

enum class RobustLoss { kTrivial, kHuber, kSoftL1, kCauchy };

struct BundleAdjustmentOptions {
  // Robust loss on reprojection residuals and its scale (px): residuals
  // beyond the scale are down-weighted (see ceres/loss_function.h).
  RobustLoss loss = RobustLoss::kCauchy;
  double loss_scale_px = 1.0;
  // Standard deviation of one image coordinate (px): reprojection residuals
  // are weighted by 1/sigma^2 (a ceres::ScaledLoss around the robust loss,
  // so the down-weighting in pixels is unchanged). It sets the weight of the
  // images against the GNSS and intrinsics priors; at 1 px for 0.2 px
  // features, RTK white noise bends the block (docs/sfm.md).
  double reprojection_sigma_px = 1.0;
  // Camera position priors from GNSS.
  bool use_gnss_prior = true;
  // Prior sigma (m) per axis when the receiver gives none (vertical:
  // gnss_sigma_v_m when > 0, else gnss_sigma_m).
  double gnss_sigma_m = 3.0;
  double gnss_sigma_v_m = 0;
  // Lower bounds of the prior sigmas east/north/up (m), e.g. raised by
  // variance component estimation when the GNSS is worse than claimed.
  Eigen::Vector3d gnss_min_sigma_m = Eigen::Vector3d::Zero();
  // Time-correlated GNSS error: the claimed sigma is split into a white part
  // sqrt(1 - f^2) sigma and a bias b(t) of sigma f sigma, linear between
  // knots every gnss_bias_knot_s seconds of image time (Image::t_s), with a
  // first-order Gauss-Markov prior of correlation time gnss_bias_tau_s
  // (the GNSS shift-and-drift correction of classic aerial triangulation,
  // made continuous). 0 = off; images without a time keep the plain prior.
  // On the simulated survey: consumer centres after a similarity 7.9 ->
  // 3.8 cm, RTK centres 3.7 -> 3.5 cm; caliterra unchanged (docs/sfm.md).
  double gnss_bias_knot_s = 10;
  double gnss_bias_fraction = 0.8;
  double gnss_bias_tau_s = 60;
  // The bias must not absorb a scale change of the block (a bias growing
  // with the distance from the site centre is a scale): its mean component
  // along the radial direction of the fixes from their centroid is held to
  // 0 with this sigma, relative to the mean radius (1e-4 = 100 ppm), unless
  // three or more ground control points fix the scale.
  double gnss_bias_scale_sigma = 1e-4;
  // Weak priors on the optical axis (camera z in the world) of some images,
  // by index into scene.images: they fix the roll of a strip of images
  // whose centres lie on a line, which GNSS leaves free (the solver would
  // wander along it; sfm/leveling.h).
  std::map<int, Eigen::Vector3d> optical_axis_priors;
  double optical_axis_prior_sigma_deg = 10.0;
  // Camera-to-ground priors (sfm/height_priors_internal.h): sources other than the
  // GNSS that fix the block's scale and ground height. "The ground under a
  // camera" is the mean of the points it sees nearest its principal point.
  // Range finder (Image::range_m along the optical axis): their mean depth
  // in the camera = the range, sigma Image::range_sigma_m.
  bool use_range_prior = true;
  // DJI RelativeAltitude (height above the take-off point): the camera's
  // height above those points = relative altitude + o, one offset o for
  // the flight (take-off ground vs the ground under the cameras) with
  // prior sigma relative_altitude_offset_sigma_m; white noise (barometer)
  // relative_altitude_sigma_m per image.
  bool use_relative_altitude = true;
  double relative_altitude_sigma_m = 0.3;
  double relative_altitude_offset_sigma_m = 1.0;
  // A known ground height in the world frame (m; --ground-alt or
  // --flight-height): the mean height of those points over all cameras
  // equals it, with sigma ground_up_sigma_m for the whole block.
  std::optional<double> ground_up_m;
  double ground_up_sigma_m = 0.5;
  // Points per camera for "the ground under it", and the search radius as
  // a share of the image diagonal (at least 3 points or no prior).
  int ground_points_per_image = 12;
  double ground_point_radius = 0.12;
  // Robust loss on these priors (sigma units).
  double height_loss_scale = 3.0;
  // Robust loss on the GNSS prior (in sigma units; trivial = Gaussian).
  RobustLoss gnss_loss = RobustLoss::kHuber;
  double gnss_loss_scale = 3.0;
  // Without any GNSS prior, a weak prior (m) on camera centres at their
  // initial values fixes the gauge (similarity) of the problem.
  double gauge_sigma_m = 1000.0;
  // Which parameters are refined.
  bool refine_poses = true;
  bool refine_points = true;
  bool refine_focal = true;
  bool refine_principal_point = true;
  // k1, k2 of radtan (a camera without distortion becomes radtan) or of
  // equidistant.
  bool refine_distortion = true;
  // Calibrated cameras (Scene::calibrated_camera_ids): focal length,
  // distortion and, unless refine_calibrated_principal_point, the principal
  // point are held whatever the flags above say. Over flat ground a
  // principal-point shift is the same as a camera shift: left free it
  // drifts 2-3 px and moves whole survey lines sideways by 0.4 m in
  // opposite directions (docs/sfm.md).
  std::set<int> calibrated_camera_ids;
  bool refine_calibrated_principal_point = false;
  // Intrinsics priors: focal sigma relative to the initial focal, principal
  // point sigma relative to the image width, k1/k2 sigma (absolute).
  double focal_prior_sigma_rel = 0.05;
  double principal_point_prior_sigma_rel = 0.02;
  double distortion_prior_sigma = 0.1;
  // Solver (Ceres, sparse Schur with SuiteSparse, non-monotonic steps,
  // silent: bundle_adjustment.cc). Function tolerance 1e-5: nearly planar
  // blocks creep along the focal/height valley for hundreds of iterations
  // at 1e-6 without a visible change.
  int max_iterations = 100;
  double function_tolerance = 1e-5;
  // Solver threads: 1, because more are not reproducible (see
  // bundle_adjustment.cc).
  int solver_threads = 1;

  bool Check(std::string* error) const;
};

// One observation: image index into scene.images, point index into
// scene.points, observed (distorted) pixel.
struct BaObservation {
  int image_idx = 0;
  int point_idx = 0;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

struct BundleAdjustmentSummary {
  bool success = false;
  std::string message;
  int num_images = 0;
  int num_points = 0;
  int num_observations = 0;
  int num_gnss_priors = 0;
  int num_control_points = 0;   // GCPs in the adjustment (seen by active images)
  int num_gnss_bias_knots = 0;  // 0 = bias model off
  double gnss_bias_rms_m = 0;   // RMS of the estimated bias knots (3D)
  // Mean radial component of the bias at the fixes over their mean radius:
  // the scale the bias took up (held near 0 by gnss_bias_scale_sigma).
  double gnss_bias_scale = 0;
  // Camera-to-ground priors in the adjustment (sfm/height_priors_internal.h).
  int num_range_priors = 0;
  int num_relative_altitude_priors = 0;
  int num_ground_up_priors = 0;
  double range_residual_rms_m = 0;        // mean depth near the centre - range
  double relative_altitude_offset_m = 0;  // the flight's offset o
  double initial_rmse_px = 0;
  double final_rmse_px = 0;
  // Sigma of one image coordinate after the solve (px): the a posteriori
  // sigma of unit weight, sqrt(sum of squared residuals / redundancy), for
  // variance component estimation.
  double final_sigma_px = 0;
  int iterations = 0;
  double seconds = 0;
  std::string ceres_brief;
};

// Refines poses of active images (image_active[i] != 0), points with >= 2
// active observations and the intrinsics of the cameras they use, in place.
// `camera_priors` holds the reference intrinsics for the priors (usually the
// cameras before SfM); cameras absent from it use their current values.
// Images keep their pose_source; the caller decides what was registered.
BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     const std::vector<BaObservation>& observations,
                                     const std::vector<char>& image_active,
                                     const std::map<int, Camera>& camera_priors, Scene* scene);

// Reprojection error (px) of one observation with the scene's current
// values; +inf when the point is behind the camera.
double ObservationErrorPx(const Scene& scene, const BaObservation& obs);

// Share of a GNSS prior sigma that is white noise: sqrt(1 - f^2) with the
// bias model on (f = gnss_bias_fraction), else 1.
double GnssWhiteFraction(const BundleAdjustmentOptions& options);

// GNSS prior sigma (m, east/north/up) of an image under these options.
Eigen::Vector3d GnssSigma(const BundleAdjustmentOptions& options, const GnssPrior& prior);

}  // namespace evortho
