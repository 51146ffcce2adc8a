// Stage 5b of SfM: camera rotations refined from pairwise relative
// rotations (issue 4, stage 5: "track heading + nadir, then refined from
// pairwise relative rotations").
//
// 1. A relative rotation per verified pair from its inliers, normalised and
//    undistorted with the known intrinsics: for near-planar nadir scenes the
//    homography decomposition (Malis & Vargas, "Deeper understanding of the
//    homography decomposition for vision-based control", INRIA RR-6303,
//    2007; cv::decomposeHomographyMat), choosing the solution whose plane
//    normal is closest to the current "down" in both cameras and whose
//    rotation is closest to the current relative rotation; otherwise the
//    essential matrix (Nister's five-point solver in cv::findEssentialMat +
//    cv::recoverPose's cheirality test).
// 2. Robust rotation averaging (Hartley, Trumpf, Dai & Li, "Rotation
//    averaging", IJCV 2013; Chatterjee & Govindu, "Efficient and robust
//    large-scale rotation averaging", ICCV 2013): minimise
//        sum_ij w_ij rho(|log(R_ij^T R_j R_i^T)|^2 / s^2)
//    over the cam_from_world rotations R_i (Ceres, quaternion manifold,
//    Cauchy loss rho), started at the current rotations. Relative rotations
//    fix the rotations only up to one global rotation (the gauge); a weak
//    prior towards the initial rotations sets it at their mean, which for a
//    nadir initialisation means "the block looks straight down on
//    average". Pairs whose residual stays above a threshold are rejected
//    and the problem is re-solved.
// 3. Optionally the block is levelled with the measured ground-plane
//    normals of the homography pairs (assumes level ground on average) and
//    camera centres are moved so that each principal ray still hits the
//    ground point the layout put under it (the nadir layout is consistent
//    with nadir rotations only through that point).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/matching.h"

namespace evortho {

struct RelativeRotationOptions {
  // Pairs with fewer verified inliers (or fewer left after re-estimation
  // and the cheirality test) are not used.
  int min_inliers = 30;
  // Pairs whose camera centres (current poses) are closer than this
  // fraction of their mean height above ground are not used: the
  // essential matrix is ill-conditioned without baseline.
  double min_baseline_ratio = 0.03;
  // The homography branch is used when the homography has at least this
  // fraction of the fundamental matrix's inliers (near-planar scenes, where
  // the essential matrix is degenerate).
  double homography_inlier_fraction = 0.8;
  // RANSAC inlier threshold of the re-estimation in normalised
  // coordinates, given in pixels (divided by the focal length), and its
  // confidence.
  double ransac_threshold_px = 1.5;
  double ransac_confidence = 0.999;
  // Threads over pairs (0 = OpenMP default).
  int num_threads = 0;
  bool Check(std::string* error) const;
};

// The relative rotation of one pair: cam_b_from_cam_a = R_b R_a^T.
struct RelativeRotation {
  int image_a = 0, image_b = 0;  // indices into scene.images
  Eigen::Quaterniond b_from_a = Eigen::Quaterniond::Identity();
  TwoViewModel model = TwoViewModel::kNone;  // kHomography or kFundamental
  int num_inliers = 0;                       // supporting the estimate
  // Homography branch: unit ground-plane normal in camera a, pointing from
  // the camera towards the plane (world "down" seen from camera a).
  Eigen::Vector3d normal_in_a = Eigen::Vector3d::Zero();
  // Homography branch: |t| / d, baseline over the distance to the plane
  // (the normal's precision grows with it).
  double baseline_over_depth = 0;
};

struct RelativeRotationSummary {
  int num_pairs = 0;           // verified pairs considered
  int num_estimated = 0;       // relative rotations returned
  int num_homography = 0;      // of those, from the homography branch
  int num_essential = 0;       // from the essential matrix
  int num_few_inliers = 0;     // rejected: too few inliers
  int num_short_baseline = 0;  // rejected: baseline too small
  int num_failed = 0;          // rejected: estimation failed
  double seconds = 0;
};

// One pair: estimates the relative rotation from the inliers of `geometry`
// with the cameras' intrinsics; `b_from_a_prior` (current relative rotation)
// and `down_in_a` / `down_in_b` (current world down in each camera) choose
// among the homography decompositions. Returns false (and why) when the
// pair cannot be used.
bool EstimateRelativeRotation(const RelativeRotationOptions& options, const Camera& camera_a,
                              const Camera& camera_b, const ImageFeatures& features_a,
                              const ImageFeatures& features_b, const TwoViewGeometry& geometry,
                              const Eigen::Quaterniond& b_from_a_prior,
                              const Eigen::Vector3d& down_in_a, const Eigen::Vector3d& down_in_b,
                              RelativeRotation* result, std::string* why = nullptr);

// All verified pairs between `active` images, with the scene's current
// poses as priors and `ground_up_m` (world up of the ground) for the
// baseline test.
std::vector<RelativeRotation> EstimateRelativeRotations(
    const RelativeRotationOptions& options, const Scene& scene,
    const std::vector<ImageFeatures>& features, const std::vector<TwoViewGeometry>& geometries,
    const std::vector<char>& active, double ground_up_m, RelativeRotationSummary* summary);

struct RotationAveragingOptions {
  RelativeRotationOptions relative;
  // Cauchy loss scale on a pair's residual angle (deg): residuals well
  // below it count quadratically, far above it logarithmically.
  double loss_scale_deg = 1.0;
  // Weak prior of every rotation towards its initial value (deg, 1 sigma):
  // it only sets the gauge (the global rotation), see the file comment.
  double prior_sigma_deg = 20.0;
  // Pair weight = inliers / median inliers, clamped to [1/cap, cap].
  double max_weight_ratio = 4.0;
  // After each solve, pairs whose residual exceeds this (deg) are rejected
  // and the problem is re-solved (at most `max_rounds` solves).
  double max_residual_deg = 2.0;
  int max_rounds = 4;
  // Images with a given attitude (Image::attitude) keep their rotation.
  // Off: a given attitude is only part of the start (its tilt, the images'
  // heading: sfm/given_attitudes.h) and of the gauge prior; held, a gimbal
  // survey whose every image has one has nothing left to average.
  bool hold_given_attitudes = false;
  // Level the block so that the mean measured ground normal (homography
  // pairs) points straight down; assumes the ground is level on average.
  bool level_with_ground_normals = false;
  // At least this many homography pairs to level.
  int min_level_pairs = 5;
  // Move each camera centre so that its principal ray still meets the
  // ground (ground_up_m) where it did before (height kept).
  bool keep_principal_ground_point = true;
  // Solver iterations per round (Ceres, sparse normal Cholesky, one
  // thread, silent).
  int max_iterations = 50;

  bool Check(std::string* error) const;
};

struct RotationAveragingSummary {
  bool success = false;
  std::string message;  // why nothing was done, if so
  RelativeRotationSummary relative;
  int num_images = 0;  // rotations optimised (free)
  int num_pairs_used = 0;
  int num_pairs_rejected = 0;  // residual above max_residual_deg
  // Median residual angle (deg) of all estimated pairs at the initial
  // rotations, and of the used pairs after averaging.
  double median_residual_before_deg = 0;
  double median_residual_after_deg = 0;
  // Median / max change of the rotations from their initial values (deg).
  double median_change_deg = 0;
  double max_change_deg = 0;
  double level_correction_deg = 0;  // applied by level_with_ground_normals
  int rounds = 0;
  int iterations = 0;  // Ceres iterations over all rounds
  double seconds = 0;
  std::string BriefReport() const;
};

// The averaging alone: `cam_from_world` (one rotation per image) is updated
// in place for images with `free_image` set; the others are held
// constant. `pair_used` (out, optional) flags the pairs kept.
RotationAveragingSummary AverageRotations(const RotationAveragingOptions& options,
                                          const std::vector<RelativeRotation>& pairs,
                                          const std::vector<char>& free_image,
                                          std::vector<Eigen::Quaterniond>* cam_from_world,
                                          std::vector<char>* pair_used = nullptr);

// The whole stage on a scene after the layout: relative rotations,
// averaging, optional levelling, centres adjusted; rotations of `active`
// images are replaced. `ground_up_m` is the layout's ground height.
RotationAveragingSummary RefineRotations(const RotationAveragingOptions& options,
                                         const std::vector<ImageFeatures>& features,
                                         const std::vector<TwoViewGeometry>& geometries,
                                         const std::vector<char>& active, double ground_up_m,
                                         Scene* scene);

}  // namespace evortho
