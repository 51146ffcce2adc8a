// Camera pose accuracy against known truth (simulator truth/poses.csv, an
// RTK/INS log): camera centre and rotation errors per image, optionally
// after a 7-DoF similarity alignment (Umeyama 1991, least squares over the
// camera centres), which is how relative accuracy is judged when the block
// is only georeferenced by biased consumer GNSS.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"

namespace evortho {

struct PoseEvalOptions {
  // Align the estimated centres to the true ones by a similarity (scale,
  // rotation, translation) before measuring; false = absolute errors.
  bool align_similarity = false;
  bool Check(std::string* error) const;
};

struct PoseError {
  std::string name;
  double centre_m = 0;      // |C_est - C_true|
  double horizontal_m = 0;  // east/north part
  double vertical_m = 0;    // signed up difference (est - true)
  double rotation_deg = 0;  // angle of R_true^T R_est (world_from_cam)
};

struct PoseEvalSummary {
  int num_images = 0;    // images in the scenes
  int num_compared = 0;  // with a pose in both
  std::vector<std::string> missing;  // images without a pose in one of them
  double centre_rmse_m = 0, centre_median_m = 0, centre_max_m = 0;
  double horizontal_rmse_m = 0, vertical_rmse_m = 0;
  double rotation_median_deg = 0, rotation_p90_deg = 0, rotation_max_deg = 0;
  // The alignment applied (identity without align_similarity):
  // C_aligned = scale * R * C_est + t (local ENU, m).
  double scale = 1;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  std::vector<PoseError> per_image;

  std::string BriefReport() const;
};

// Compares `estimated` with `truth`: two scenes over the same images (same
// order and names, same SiteFrame). Throws evortho::Error when the scenes
// differ or fewer than 3 images (similarity) / 1 image have both poses.
PoseEvalSummary EvaluatePoses(const PoseEvalOptions& options, const Scene& estimated,
                              const Scene& truth);

}  // namespace evortho
