#include "eval/pose_evaluation.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include <Eigen/Geometry>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {

bool GroundHeightPairValid(double estimated_m, double true_m) {
  return std::isnan(estimated_m) == std::isnan(true_m) && !std::isinf(estimated_m) &&
         !std::isinf(true_m);
}

bool PoseEvalOptions::Check(std::string* error) const {
  if (!GroundHeightPairValid(estimated_ground_up_m, true_ground_up_m)) {
    if (error) *error = "pose evaluation: give both ground heights (estimated and true) or neither";
    return false;
  }
  return true;
}

namespace {

// Indices of the images with a pose in both scenes; the others go to
// `missing`. Throws when the scenes are not over the same images.
std::vector<int> CommonPosedImages(const Scene& estimated, const Scene& truth,
                                   std::vector<std::string>* missing) {
  if (estimated.images.size() != truth.images.size())
    throw Error(Str() << "pose evaluation: " << estimated.images.size() << " estimated vs "
                      << truth.images.size() << " true images");
  std::vector<int> both;
  for (size_t i = 0; i < truth.images.size(); ++i) {
    if (estimated.images[i].name != truth.images[i].name)
      throw Error(Str() << "pose evaluation: image " << i << " is '" << estimated.images[i].name
                        << "' in the estimate but '" << truth.images[i].name << "' in the truth");
    if (estimated.images[i].HasPose() && truth.images[i].HasPose())
      both.push_back(int(i));
    else
      missing->push_back(truth.images[i].name);
  }
  return both;
}

// Errors of the estimated poses mapped by C -> scale * R * C + t (and
// world_from_cam rotations by R) against the truth.
PoseErrorStats MeasureErrors(const Scene& estimated, const Scene& truth,
                             const std::vector<int>& both, double scale,
                             const Eigen::Matrix3d& rotation, const Eigen::Vector3d& translation) {
  PoseErrorStats st;
  std::vector<double> centre, horizontal, vertical_abs, rot;
  double dz_sum = 0;
  for (int i : both) {
    const Image& e = estimated.images[i];
    const Image& t = truth.images[i];
    const Eigen::Vector3d c =
        scale * rotation * e.cam_from_world.Inverse().translation + translation;
    const Eigen::Vector3d d = c - t.cam_from_world.Inverse().translation;
    const Eigen::Matrix3d r_est =
        rotation * e.cam_from_world.rotation.toRotationMatrix().transpose();
    const Eigen::Matrix3d r_true = t.cam_from_world.rotation.toRotationMatrix().transpose();
    PoseError pe;
    pe.name = t.name;
    pe.centre_m = d.norm();
    pe.horizontal_m = d.head<2>().norm();
    pe.vertical_m = d.z();
    pe.rotation_deg = Eigen::AngleAxisd(r_true.transpose() * r_est).angle() * 180.0 / M_PI;
    centre.push_back(pe.centre_m);
    horizontal.push_back(pe.horizontal_m);
    vertical_abs.push_back(std::abs(pe.vertical_m));
    dz_sum += pe.vertical_m;
    rot.push_back(pe.rotation_deg);
    st.per_image.push_back(pe);
  }
  auto max_of = [](const std::vector<double>& v) { return *std::max_element(v.begin(), v.end()); };
  st.centre_rmse_m = Rms(centre);
  st.centre_median_m = Quantile(centre, 0.5);
  st.centre_max_m = max_of(centre);
  st.horizontal_rmse_m = Rms(horizontal);
  st.horizontal_median_m = Quantile(horizontal, 0.5);
  st.horizontal_max_m = max_of(horizontal);
  st.vertical_rmse_m = Rms(vertical_abs);
  st.vertical_median_m = Quantile(vertical_abs, 0.5);
  st.vertical_max_m = max_of(vertical_abs);
  st.height_bias_m = dz_sum / double(both.size());
  st.rotation_median_deg = Quantile(rot, 0.5);
  st.rotation_p90_deg = Quantile(rot, 0.9);
  st.rotation_max_deg = max_of(rot);
  return st;
}

// Scale and rigid part of the least-squares similarity dst ~ s R src + t
// (Umeyama 1991).
void FitSimilarity(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst, double* scale,
                   Eigen::Matrix3d* rotation, Eigen::Vector3d* translation) {
  const Eigen::Matrix4d T = Eigen::umeyama(src, dst, true);
  const Eigen::Matrix3d sR = T.topLeftCorner<3, 3>();
  *scale = std::cbrt(sR.determinant());
  if (rotation) *rotation = sR / *scale;
  if (translation) *translation = T.topRightCorner<3, 1>();
}

std::string StatsLine(const PoseErrorStats& st) {
  std::ostringstream o;
  o << "centre RMSE " << st.centre_rmse_m << " m (horizontal " << st.horizontal_rmse_m
    << ", vertical " << st.vertical_rmse_m << ", median " << st.centre_median_m << ", max "
    << st.centre_max_m << "), height bias " << st.height_bias_m << " m, rotation median "
    << st.rotation_median_deg << " deg (p90 " << st.rotation_p90_deg << ", max "
    << st.rotation_max_deg << ")";
  return o.str();
}

// From the centres EvaluatePoses already has (one column per compared image).
AboveGroundStats MeasureAboveGround(const PoseEvalOptions& o, const Eigen::Matrix3Xd& est_c,
                                    const Eigen::Matrix3Xd& true_c) {
  AboveGroundStats a;
  if (std::isnan(o.estimated_ground_up_m) || est_c.cols() == 0) return a;
  a.measured = true;
  a.ground_error_m = o.estimated_ground_up_m - o.true_ground_up_m;
  double sum = 0, sum2 = 0, sum_est = 0, sum_true = 0;
  for (Eigen::Index k = 0; k < est_c.cols(); ++k) {
    const double est = est_c(2, k) - o.estimated_ground_up_m;
    const double tru = true_c(2, k) - o.true_ground_up_m;
    sum += est - tru;
    sum2 += (est - tru) * (est - tru);
    a.max_m = std::max(a.max_m, std::abs(est - tru));
    sum_est += est;
    sum_true += tru;
  }
  const double n = static_cast<double>(est_c.cols());
  a.bias_m = sum / n;
  a.rmse_m = std::sqrt(sum2 / n);
  a.scale = sum_true != 0 ? sum_est / sum_true : std::numeric_limits<double>::quiet_NaN();
  return a;
}

}  // namespace

PoseEvalSummary EvaluatePoses(const PoseEvalOptions& options, const Scene& estimated,
                              const Scene& truth) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  PoseEvalSummary s;
  s.num_images = int(truth.images.size());
  const std::vector<int> both = CommonPosedImages(estimated, truth, &s.missing);
  s.num_compared = int(both.size());
  const int min_needed = options.align_similarity ? 3 : 1;
  if (s.num_compared < min_needed)
    throw Error(Str() << "pose evaluation: only " << s.num_compared
                      << " images have both an estimated and a true pose (need " << min_needed
                      << ")");

  // 1. Absolute: no fit.
  s.absolute = MeasureErrors(estimated, truth, both, 1.0, Eigen::Matrix3d::Identity(),
                             Eigen::Vector3d::Zero());

  // 2. Layout scale: similarity truth -> estimate, reported, not applied.
  Eigen::Matrix3Xd est_c(3, both.size()), true_c(3, both.size());
  for (size_t k = 0; k < both.size(); ++k) {
    est_c.col(k) = estimated.images[both[k]].cam_from_world.Inverse().translation;
    true_c.col(k) = truth.images[both[k]].cam_from_world.Inverse().translation;
  }
  if (both.size() >= 3) {
    FitSimilarity(true_c, est_c, &s.layout_scale, nullptr, nullptr);
    s.layout_scale_ppm = (s.layout_scale - 1) * 1e6;
  }

  s.above_ground = MeasureAboveGround(options, est_c, true_c);

  // 3. Optional: after a similarity estimate -> truth.
  if (options.align_similarity) {
    FitSimilarity(est_c, true_c, &s.alignment_scale, &s.alignment_rotation,
                  &s.alignment_translation);
    s.after_similarity = MeasureErrors(estimated, truth, both, s.alignment_scale,
                                       s.alignment_rotation, s.alignment_translation);
    s.aligned = true;
  }
  return s;
}

std::string PoseEvalSummary::BriefReport() const {
  std::ostringstream o;
  o << "absolute (no fit): " << num_compared << "/" << num_images
    << " images compared: " << StatsLine(absolute) << "\n"
    << "layout scale (similarity truth -> estimate, not applied): ";
  if (std::isfinite(layout_scale))
    o << layout_scale << " (" << layout_scale_ppm << " ppm)";
  else
    o << "n/a (fewer than 3 images)";
  if (above_ground.measured)
    o << "\nheight above ground (absolute, each over its own ground): bias " << above_ground.bias_m
      << " m, RMS " << above_ground.rmse_m << " m, max " << above_ground.max_m << " m, ratio "
      << above_ground.scale << " (" << (above_ground.scale - 1) * 1e6
      << " ppm); ground height error " << above_ground.ground_error_m << " m";
  if (aligned)
    o << "\nafter a similarity fit (scale " << alignment_scale << ", translation "
      << alignment_translation.transpose()
      << " m, applied to the estimate): " << StatsLine(after_similarity);
  return o.str();
}

}  // namespace evortho
