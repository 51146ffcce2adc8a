// Parts of the bundle-adjustment problem: GNSS bias knots and the pose
// priors (GNSS position, optical axis, gauge).
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/statistics.h"
#include "sfm/bundle_costs_internal.h"
#include "sfm/bundle_problem_internal.h"

namespace evortho {
namespace {

// Holds the bias free of a scale of the fixes about their centroid.
void AddBiasScaleConstraint(const BundleAdjustmentOptions& options, std::vector<Eigen::Vector3d> c,
                            std::vector<Eigen::Vector3d>* knots, ceres::Problem* problem) {
  if (c.empty()) return;
  std::vector<double*> blocks;
  for (auto& b : *knots) blocks.push_back(b.data());
  problem->AddResidualBlock(new BiasScaleCost(std::move(c), options.gnss_bias_scale_sigma), nullptr,
                            blocks);
}

bool AnyGnssPrior(const BundleAdjustmentOptions& options, const Scene& scene,
                  const std::vector<char>& image_used) {
  bool any_gnss = false;
  for (size_t i = 0; i < scene.images.size(); ++i)
    any_gnss |= image_used[i] && options.use_gnss_prior && scene.images[i].prior.valid;
  return any_gnss;
}

}  // namespace

std::vector<Eigen::Vector3d> BiasScaleCoefficients(const BundleAdjustmentOptions& options,
                                                   const Scene& scene,
                                                   const std::vector<char>& image_used,
                                                   double t_first, size_t num_knots) {
  std::vector<int> idx;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (!image_used[i] || !im.prior.valid || !std::isfinite(im.t_s) ||
        !im.prior.position_in_world.allFinite())
      continue;
    idx.push_back(static_cast<int>(i));
    centroid += im.prior.position_in_world;
  }
  if (idx.size() < 3) return {};
  centroid /= static_cast<double>(idx.size());
  double radius = 0;
  for (int i : idx) radius += (scene.images[i].prior.position_in_world - centroid).norm();
  radius /= static_cast<double>(idx.size());
  if (!(radius > 0)) return {};
  std::vector<Eigen::Vector3d> c(num_knots, Eigen::Vector3d::Zero());
  const double norm = 1.0 / (static_cast<double>(idx.size()) * radius * radius);
  for (int i : idx) {
    const Image& im = scene.images[i];
    const double u = (im.t_s - t_first) / options.gnss_bias_knot_s;
    const int k = std::clamp(static_cast<int>(std::floor(u)), 0, static_cast<int>(num_knots) - 2);
    const Eigen::Vector3d d = (im.prior.position_in_world - centroid) * norm;
    c[k] += (1 - (u - k)) * d;
    c[k + 1] += (u - k) * d;
  }
  return c;
}

void AddGnssBiasKnots(const BundleAdjustmentOptions& options, const Scene& scene,
                      int num_control_points, BundleProblem* bp, ceres::Problem* problem) {
  const int n_images = static_cast<int>(scene.images.size());
  const std::vector<char>& image_used = bp->image_used;
  const bool any_gnss = AnyGnssPrior(options, scene, image_used);
  // GNSS bias knots over the time span of the timed, GNSS-carrying images.
  double t_first = std::numeric_limits<double>::infinity(), t_last = -t_first;
  std::vector<Eigen::Vector3d> sigmas;
  for (int i = 0; i < n_images; ++i) {
    const Image& im = scene.images[i];
    if (!image_used[i] || !im.prior.valid || !std::isfinite(im.t_s)) continue;
    t_first = std::min(t_first, im.t_s);
    t_last = std::max(t_last, im.t_s);
    sigmas.push_back(GnssSigma(options, im.prior));
  }
  bp->t_first = t_first;
  std::vector<Eigen::Vector3d>& bias_knots = bp->bias_knots;
  Eigen::Vector3d bias_sigma = Eigen::Vector3d::Zero();
  if (any_gnss && options.refine_poses && options.gnss_bias_knot_s > 0 && t_last > t_first &&
      2 * sigmas.size() >
          static_cast<size_t>(std::count(image_used.begin(), image_used.end(), 1))) {
    const int num_knots =
        static_cast<int>(std::floor((t_last - t_first) / options.gnss_bias_knot_s)) + 2;
    bias_knots.assign(num_knots, Eigen::Vector3d::Zero());
    for (int k = 0; k < 3; ++k) {
      std::vector<double> v;
      for (const auto& sg : sigmas) v.push_back(sg(k));
      bias_sigma(k) = options.gnss_bias_fraction * Median(v, 0);
    }
    // b_0 ~ N(0, sigma_b^2), then the Gauss-Markov steps.
    problem->AddResidualBlock(new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                                  new PositionPriorCost(Eigen::Vector3d::Zero(), bias_sigma)),
                              nullptr, bias_knots[0].data());
    bp->bias_scale_c =
        BiasScaleCoefficients(options, scene, image_used, t_first, bias_knots.size());
    // Three or more GCPs fix the scale themselves: the bias may then take up
    // a scale error of the receiver.
    if (num_control_points < 3)
      AddBiasScaleConstraint(options, bp->bias_scale_c, &bias_knots, problem);
    const double phi = std::exp(-options.gnss_bias_knot_s / options.gnss_bias_tau_s);
    for (int k = 1; k < num_knots; ++k)
      problem->AddResidualBlock(new ceres::AutoDiffCostFunction<GaussMarkovCost, 3, 3, 3>(
                                    new GaussMarkovCost(phi, bias_sigma)),
                                nullptr, bias_knots[k - 1].data(), bias_knots[k].data());
  }
}

int AddPosePriors(const BundleAdjustmentOptions& options, const Scene& scene, BundleProblem* bp,
                  ceres::Problem* problem) {
  const int n_images = static_cast<int>(scene.images.size());
  const bool any_gnss = AnyGnssPrior(options, scene, bp->image_used);
  const double white_fraction = GnssWhiteFraction(options);
  const std::vector<Eigen::Vector3d>& bias_knots = bp->bias_knots;
  int num_gnss_priors = 0;
  for (int i = 0; i < n_images; ++i) {
    if (!bp->image_used[i]) continue;
    problem->SetManifold(bp->q_cw[i].data(), new ceres::QuaternionManifold());
    if (!options.refine_poses) {
      problem->SetParameterBlockConstant(bp->q_cw[i].data());
      problem->SetParameterBlockConstant(bp->centers[i].data());
      continue;
    }
    if (const auto it = options.optical_axis_priors.find(i);
        it != options.optical_axis_priors.end())
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<AxisPriorCost, 3, 4>(
              new AxisPriorCost(it->second, options.optical_axis_prior_sigma_deg * M_PI / 180)),
          nullptr, bp->q_cw[i].data());
    const GnssPrior& prior = scene.images[i].prior;
    if (any_gnss) {
      if (prior.valid && prior.position_in_world.allFinite()) {
        const double t = scene.images[i].t_s;
        if (!bias_knots.empty() && std::isfinite(t)) {
          const double u = (t - bp->t_first) / options.gnss_bias_knot_s;
          const int k = std::clamp(static_cast<int>(std::floor(u)), 0,
                                   static_cast<int>(bias_knots.size()) - 2);
          problem->AddResidualBlock(
              new ceres::AutoDiffCostFunction<BiasedPositionPriorCost, 3, 3, 3, 3>(
                  new BiasedPositionPriorCost(prior.position_in_world,
                                              white_fraction * GnssSigma(options, prior), u - k)),
              MakeLoss(options.gnss_loss, options.gnss_loss_scale), bp->centers[i].data(),
              bp->bias_knots[k].data(), bp->bias_knots[k + 1].data());
        } else {
          problem->AddResidualBlock(
              new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                  new PositionPriorCost(prior.position_in_world, GnssSigma(options, prior))),
              MakeLoss(options.gnss_loss, options.gnss_loss_scale), bp->centers[i].data());
        }
        ++num_gnss_priors;
      }
    } else {
      problem->AddResidualBlock(
          new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(new PositionPriorCost(
              bp->centers[i], Eigen::Vector3d::Constant(options.gauge_sigma_m))),
          nullptr, bp->centers[i].data());
    }
  }
  return num_gnss_priors;
}

}  // namespace evortho
