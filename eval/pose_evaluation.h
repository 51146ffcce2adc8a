// Camera pose accuracy against known truth (simulator truth/poses.csv, an
// RTK/INS log). Absolute figures always come first: camera centre errors
// with no fit at all (horizontal and vertical separately, the mean height
// error) and the layout scale, the scale of the least-squares similarity
// that maps the true centres onto the estimated ones (Umeyama 1991),
// reported but not applied. A scale or height error therefore shows here
// even when the block is internally sound. Optionally a second block after
// a 7-DoF similarity alignment (estimate onto truth), which is how relative
// accuracy is judged when the block is only georeferenced by biased
// consumer GNSS: that block removes exactly the scale and height error.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"

namespace evortho {

// A pair of ground heights is usable: both NaN (not given) or both finite.
bool GroundHeightPairValid(double estimated_m, double true_m);

struct PoseEvalOptions {
  // Also measure after aligning the estimated centres to the true ones by a
  // similarity (scale, rotation, translation); the absolute figures are
  // always measured.
  bool align_similarity = false;
  // Ground heights (local up of the scenes' site, m): the ground the build
  // mapped on and the true one. With both, the cameras' heights above
  // ground are compared too (what a range finder fixes, while the height
  // itself stays with the GNSS datum). NaN = not measured.
  double estimated_ground_up_m = std::numeric_limits<double>::quiet_NaN();
  double true_ground_up_m = std::numeric_limits<double>::quiet_NaN();
  bool Check(std::string* error) const;
};

// Camera heights above ground, estimate (over the estimated ground) against
// truth (over the true ground), no fit.
struct AboveGroundStats {
  bool measured = false;
  double ground_error_m = 0;  // estimated - true ground height
  double bias_m = 0;          // mean of (agl_est - agl_true): > 0 = too high above it
  double rmse_m = 0, max_m = 0;
  // mean agl_est / mean agl_true: the ground scale of a nadir mosaic.
  double scale = 1;
};

struct PoseError {
  std::string name;
  double centre_m = 0;      // |C_est - C_true|
  double horizontal_m = 0;  // east/north part
  double vertical_m = 0;    // signed up difference (est - true): the height error
  double rotation_deg = 0;  // angle of R_true^T R_est (world_from_cam)
};

// Error statistics over the compared images (m, deg).
struct PoseErrorStats {
  double centre_rmse_m = 0, centre_median_m = 0, centre_max_m = 0;
  double horizontal_rmse_m = 0, horizontal_median_m = 0, horizontal_max_m = 0;
  // Of the signed height error (est - true): RMS, median and max of |dz|,
  // and the mean (the height bias: > 0 = cameras too high).
  double vertical_rmse_m = 0, vertical_median_m = 0, vertical_max_m = 0;
  double height_bias_m = 0;
  double rotation_median_deg = 0, rotation_p90_deg = 0, rotation_max_deg = 0;
  std::vector<PoseError> per_image;
};

struct PoseEvalSummary {
  int num_images = 0;                // images in the scenes
  int num_compared = 0;              // with a pose in both
  std::vector<std::string> missing;  // images without a pose in one of them

  // Absolute errors: estimate against truth, no fit of any kind.
  PoseErrorStats absolute;
  // Layout scale before any fit: the scale of the least-squares similarity
  // mapping the true centres onto the estimated ones (C_est ~ s R C_true + t),
  // reported, not applied. < 1: the estimated block is too small (a mosaic
  // from it is too small by the same factor). NaN with fewer than 3 images.
  double layout_scale = std::numeric_limits<double>::quiet_NaN();
  double layout_scale_ppm = std::numeric_limits<double>::quiet_NaN();  // (s - 1) * 1e6
  // With both ground heights in the options.
  AboveGroundStats above_ground;

  // With align_similarity: the errors after aligning the estimate to the
  // truth by C_aligned = alignment_scale * alignment_rotation * C_est +
  // alignment_translation (local ENU, m); rotations are compared after the
  // alignment rotation too.
  bool aligned = false;
  PoseErrorStats after_similarity;
  double alignment_scale = 1;
  Eigen::Matrix3d alignment_rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d alignment_translation = Eigen::Vector3d::Zero();

  // Absolute figures first, then the after-similarity block (if any), one
  // line each, each saying which it is.
  std::string BriefReport() const;
};

// Compares `estimated` with `truth`: two scenes over the same images (same
// order and names, same SiteFrame). Throws evortho::Error when the scenes
// differ or fewer than 3 images (similarity) / 1 image have both poses.
PoseEvalSummary EvaluatePoses(const PoseEvalOptions& options, const Scene& estimated,
                              const Scene& truth);

}  // namespace evortho
