#include "sfm/height_priors_internal.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "core/logging.h"

namespace evortho {
namespace {

// (mean depth of the points in the camera - range) / sigma.
// Blocks: q_cw (4), centre (3), then one block (3) per point.
struct RangeCost {
  RangeCost(double range_m, double sigma_m, int num_points)
      : range_(range_m), inv_sigma_(1 / sigma_m), n_(num_points) {}
  template <typename T>
  bool operator()(T const* const* p, T* r) const {
    const T* q = p[0];
    const T* c = p[1];
    T depth = T(0);
    for (int k = 0; k < n_; ++k) {
      const T* X = p[2 + k];
      const T d[3] = {X[0] - c[0], X[1] - c[1], X[2] - c[2]};
      T pc[3];
      ceres::QuaternionRotatePoint(q, d, pc);
      depth += pc[2];
    }
    r[0] = (depth / T(n_) - T(range_)) * T(inv_sigma_);
    return true;
  }
  double range_, inv_sigma_;
  int n_;
};

// (C_up - mean point up - relative altitude - offset) / sigma.
// Blocks: centre (3), offset (1), then one block (3) per point.
struct RelativeAltitudeCost {
  RelativeAltitudeCost(double height_m, double sigma_m, int num_points)
      : height_(height_m), inv_sigma_(1 / sigma_m), n_(num_points) {}
  template <typename T>
  bool operator()(T const* const* p, T* r) const {
    T up = T(0);
    for (int k = 0; k < n_; ++k) up += p[2 + k][2];
    r[0] = (p[0][2] - up / T(n_) - T(height_) - p[1][0]) * T(inv_sigma_);
    return true;
  }
  double height_, inv_sigma_;
  int n_;
};

// (mean point up - ground up) / sigma. Blocks: one (3) per point.
struct GroundUpCost {
  GroundUpCost(double ground_up_m, double sigma_m, int num_points)
      : ground_(ground_up_m), inv_sigma_(1 / sigma_m), n_(num_points) {}
  template <typename T>
  bool operator()(T const* const* p, T* r) const {
    T up = T(0);
    for (int k = 0; k < n_; ++k) up += p[k][2];
    r[0] = (up / T(n_) - T(ground_)) * T(inv_sigma_);
    return true;
  }
  double ground_, inv_sigma_;
  int n_;
};

// x / sigma for one scalar.
struct ScalarPriorCost {
  explicit ScalarPriorCost(double sigma) : inv_sigma_(1 / sigma) {}
  template <typename T>
  bool operator()(const T* x, T* r) const {
    r[0] = x[0] * T(inv_sigma_);
    return true;
  }
  double inv_sigma_;
};

template <typename Functor>
ceres::DynamicAutoDiffCostFunction<Functor, 4>* MakeCost(Functor* f,
                                                         const std::vector<int>& block_sizes) {
  auto* cost = new ceres::DynamicAutoDiffCostFunction<Functor, 4>(f);
  for (int b : block_sizes) cost->AddParameterBlock(b);
  cost->SetNumResiduals(1);
  return cost;
}

// Depths of the points in the camera and their spread (m).
std::pair<double, double> DepthMeanAndSpread(const Scene& scene, const Image& im,
                                             const std::vector<int>& pts) {
  double sum = 0, sq = 0;
  for (int p : pts) {
    const double z = (im.cam_from_world * scene.points[p].xyz).z();
    sum += z;
    sq += z * z;
  }
  const double n = static_cast<double>(pts.size());
  const double mean = sum / n;
  return {mean, std::sqrt(std::max(0.0, sq / n - mean * mean))};
}

}  // namespace

std::vector<std::vector<int>> GroundPointsUnderImages(
    const Scene& scene, const std::vector<BaObservation>& observations,
    const std::vector<char>& image_used, const std::vector<char>& point_used, int per_image,
    double radius) {
  std::vector<std::vector<std::pair<double, int>>> near(scene.images.size());
  for (const BaObservation& o : observations) {
    if (!image_used[o.image_idx] || !point_used[o.point_idx]) continue;
    const Camera& cam = scene.cameras.at(scene.images[o.image_idx].camera_id);
    const double diag = std::hypot(cam.width, cam.height);
    const double d = (o.pixel - Eigen::Vector2d(cam.cx, cam.cy)).norm() / diag;
    if (d <= radius) near[o.image_idx].push_back({d, o.point_idx});
  }
  std::vector<std::vector<int>> out(scene.images.size());
  for (size_t i = 0; i < near.size(); ++i) {
    auto& v = near[i];
    std::sort(v.begin(), v.end());
    v.erase(std::unique(v.begin(), v.end(),
                        [](const auto& a, const auto& b) { return a.second == b.second; }),
            v.end());
    if (v.size() < 3) continue;
    for (size_t k = 0; k < v.size() && static_cast<int>(k) < per_image; ++k)
      out[i].push_back(v[k].second);
    std::sort(out[i].begin(), out[i].end());
  }
  return out;
}

HeightPriorCounts AddHeightPriors(const BundleAdjustmentOptions& options,
                                  const std::vector<std::vector<int>>& ground_points, Scene* scene,
                                  const HeightPriorBlocks& blocks, ceres::Problem* problem) {
  HeightPriorCounts counts;
  const int n_images = static_cast<int>(scene->images.size());
  int ground_images = 0;
  for (int i = 0; i < n_images; ++i) ground_images += ground_points[i].empty() ? 0 : 1;
  bool offset_added = false;
  for (int i = 0; i < n_images; ++i) {
    const std::vector<int>& pts = ground_points[i];
    if (pts.empty()) continue;
    Image& im = scene->images[i];
    const int n = static_cast<int>(pts.size());
    std::vector<double*> xyz;
    for (int p : pts) xyz.push_back(scene->points[p].xyz.data());
    if (options.use_range_prior && im.HasRange() && std::isfinite(im.range_sigma_m) &&
        im.range_sigma_m > 0) {
      // The points average a patch the beam does not: their spread in depth
      // (relief, tilt) widens the prior.
      const double spread = DepthMeanAndSpread(*scene, im, pts).second;
      const double sigma = std::hypot(im.range_sigma_m, spread / std::sqrt(static_cast<double>(n)));
      std::vector<double*> b = {(*blocks.q_cw)[i].data(), (*blocks.centers)[i].data()};
      b.insert(b.end(), xyz.begin(), xyz.end());
      std::vector<int> sizes = {4, 3};
      sizes.insert(sizes.end(), n, 3);
      problem->AddResidualBlock(MakeCost(new RangeCost(im.range_m, sigma, n), sizes),
                                new ceres::HuberLoss(options.height_loss_scale), b);
      ++counts.range;
    }
    if (options.use_relative_altitude && im.prior.relative_altitude_m &&
        std::isfinite(*im.prior.relative_altitude_m)) {
      if (!offset_added) {
        // o ~ N(0, sigma_o^2): the take-off ground is not the mapped ground.
        problem->AddResidualBlock(
            new ceres::AutoDiffCostFunction<ScalarPriorCost, 1, 1>(
                new ScalarPriorCost(options.relative_altitude_offset_sigma_m)),
            nullptr, blocks.relative_altitude_offset);
        offset_added = true;
      }
      std::vector<double*> b = {(*blocks.centers)[i].data(), blocks.relative_altitude_offset};
      b.insert(b.end(), xyz.begin(), xyz.end());
      std::vector<int> sizes = {3, 1};
      sizes.insert(sizes.end(), n, 3);
      problem->AddResidualBlock(
          MakeCost(new RelativeAltitudeCost(*im.prior.relative_altitude_m,
                                            options.relative_altitude_sigma_m, n),
                   sizes),
          new ceres::HuberLoss(options.height_loss_scale), b);
      ++counts.relative_altitude;
    }
    if (options.ground_up_m) {
      // One measurement for the block, shared out over the images.
      const double sigma =
          options.ground_up_sigma_m * std::sqrt(static_cast<double>(ground_images));
      problem->AddResidualBlock(
          MakeCost(new GroundUpCost(*options.ground_up_m, sigma, n), std::vector<int>(n, 3)),
          new ceres::HuberLoss(options.height_loss_scale), xyz);
      ++counts.ground_up;
    }
  }
  return counts;
}

double RangeResidualRms(const Scene& scene, const std::vector<std::vector<int>>& ground_points) {
  double sq = 0;
  int n = 0;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (ground_points[i].empty() || !im.HasRange()) continue;
    const double e = DepthMeanAndSpread(scene, im, ground_points[i]).first - im.range_m;
    sq += e * e;
    ++n;
  }
  return n ? std::sqrt(sq / n) : 0.0;
}

}  // namespace evortho
