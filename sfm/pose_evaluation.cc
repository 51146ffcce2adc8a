#include "sfm/pose_evaluation.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Geometry>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {

bool PoseEvalOptions::Check(std::string* /*error*/) const { return true; }

PoseEvalSummary EvaluatePoses(const PoseEvalOptions& options, const Scene& estimated,
                              const Scene& truth) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  if (estimated.images.size() != truth.images.size())
    throw Error(Str() << "pose evaluation: " << estimated.images.size() << " estimated vs "
                      << truth.images.size() << " true images");
  PoseEvalSummary s;
  s.num_images = int(truth.images.size());
  std::vector<int> both;
  for (size_t i = 0; i < truth.images.size(); ++i) {
    if (estimated.images[i].name != truth.images[i].name)
      throw Error(Str() << "pose evaluation: image " << i << " is '" << estimated.images[i].name
                        << "' in the estimate but '" << truth.images[i].name << "' in the truth");
    if (estimated.images[i].HasPose() && truth.images[i].HasPose())
      both.push_back(int(i));
    else
      s.missing.push_back(truth.images[i].name);
  }
  s.num_compared = int(both.size());
  const int min_needed = options.align_similarity ? 3 : 1;
  if (s.num_compared < min_needed)
    throw Error(Str() << "pose evaluation: only " << s.num_compared
                      << " images have both an estimated and a true pose (need " << min_needed
                      << ")");

  Eigen::Matrix3Xd est_c(3, both.size()), true_c(3, both.size());
  for (size_t k = 0; k < both.size(); ++k) {
    est_c.col(k) = estimated.images[both[k]].cam_from_world.Inverse().translation;
    true_c.col(k) = truth.images[both[k]].cam_from_world.Inverse().translation;
  }
  if (options.align_similarity) {
    const Eigen::Matrix4d T = Eigen::umeyama(est_c, true_c, true);
    const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
    s.scale = std::cbrt(sR.determinant());
    s.rotation = sR / s.scale;
    s.translation = T.topRightCorner<3, 1>();
  }

  std::vector<double> centre, horizontal, vertical, rotation;
  for (size_t k = 0; k < both.size(); ++k) {
    const Image& e = estimated.images[both[k]];
    const Image& t = truth.images[both[k]];
    const Eigen::Vector3d c = s.scale * s.rotation * est_c.col(k) + s.translation;
    const Eigen::Vector3d d = c - true_c.col(k);
    const Eigen::Matrix3d r_est = s.rotation * e.cam_from_world.rotation.toRotationMatrix().transpose();
    const Eigen::Matrix3d r_true = t.cam_from_world.rotation.toRotationMatrix().transpose();
    const double angle = Eigen::AngleAxisd(r_true.transpose() * r_est).angle();
    PoseError pe;
    pe.name = t.name;
    pe.centre_m = d.norm();
    pe.horizontal_m = d.head<2>().norm();
    pe.vertical_m = d.z();
    pe.rotation_deg = angle * 180.0 / M_PI;
    centre.push_back(pe.centre_m);
    horizontal.push_back(pe.horizontal_m);
    vertical.push_back(pe.vertical_m);
    rotation.push_back(pe.rotation_deg);
    s.per_image.push_back(pe);
  }
  s.centre_rmse_m = Rms(centre);
  s.centre_median_m = Quantile(centre, 0.5);
  s.centre_max_m = *std::max_element(centre.begin(), centre.end());
  s.horizontal_rmse_m = Rms(horizontal);
  s.vertical_rmse_m = Rms(vertical);
  s.rotation_median_deg = Quantile(rotation, 0.5);
  s.rotation_p90_deg = Quantile(rotation, 0.9);
  s.rotation_max_deg = *std::max_element(rotation.begin(), rotation.end());
  return s;
}

std::string PoseEvalSummary::BriefReport() const {
  return Str() << num_compared << "/" << num_images << " images compared"
               << (scale != 1 || !rotation.isIdentity() ? " after similarity" : "")
               << ": centre RMSE " << centre_rmse_m << " m (horizontal " << horizontal_rmse_m
               << ", vertical " << vertical_rmse_m << ", median " << centre_median_m << ", max "
               << centre_max_m << "), rotation median " << rotation_median_deg << " deg (p90 "
               << rotation_p90_deg << ", max " << rotation_max_deg << ")";
}

}  // namespace evortho
