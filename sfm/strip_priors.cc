#include "sfm/strip_priors.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>

#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

}  // namespace

double AcrossLineSpread(const std::vector<Eigen::Vector3d>& xs) {
  if (xs.size() < 2) return 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : xs) mean += x / xs.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& x : xs) cov += (x - mean) * (x - mean).transpose() / xs.size();
  return std::sqrt(
      std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues()(1)));
}

double ResolvableSpreadM(const BundleAdjustmentOptions& ba, const Scene& work) {
  std::vector<double> sigmas_h;
  for (size_t i = 0; i < work.images.size(); ++i)
    if (work.images[i].prior.valid)
      sigmas_h.push_back(GnssSigma(ba, work.images[i].prior).head<2>().norm() / std::sqrt(2.0));
  return Median(sigmas_h, ba.gnss_sigma_m) / std::tan(M_PI / 180);
}

bool IsFreeStrip(const Scene& work, const std::vector<int>& members, double resolvable_spread_m) {
  std::vector<Eigen::Vector3d> xs;
  for (int i : members)
    if (work.images[i].prior.valid) xs.push_back(work.images[i].prior.position_in_world);
  return xs.size() >= 2 && AcrossLineSpread(xs) <= resolvable_spread_m;
}

int AddStripAxisPriors(const std::vector<std::vector<int>>& components, const Scene& work,
                       double resolvable_spread_m, BundleAdjustmentOptions* options) {
  BundleAdjustmentOptions& ba = *options;
  int strips = 0, strip_images = 0;
  for (size_t c = 1; c < components.size(); ++c) {
    if (components[c].size() < 2 || !IsFreeStrip(work, components[c], resolvable_spread_m))
      continue;
    ++strips;
    for (int i : components[c]) {
      ba.optical_axis_priors[i] = OpticalAxisInWorld(work.images[i].cam_from_world);
      ++strip_images;
    }
  }
  if (strips > 0)
    LogInfo(kStage, Str() << strips << " secondary component(s) of " << strip_images
                          << " images on a line (roll free under GNSS): weak optical-axis priors ("
                          << ba.optical_axis_prior_sigma_deg << " deg)");
  return strips;
}

}  // namespace evortho
