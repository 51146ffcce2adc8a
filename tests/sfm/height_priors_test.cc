// Camera-to-ground priors (sfm/height_priors_internal.h) and the datum uncertainty
// they feed (sfm/datum_uncertainty.h), on synthetic blocks with exact truth.
#include "sfm/height_priors_internal.h"

#include <cstdio>
#include <random>

#include <gtest/gtest.h>

#include "sfm/datum_uncertainty.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

struct Block {
  Scene scene;
  std::vector<Rigid3d> truth;
  std::vector<Eigen::Vector3d> points;
  std::vector<BaObservation> obs;
};

// Two strips at 40 m over ground with `relief_m` of relief; poses start at
// the truth, GNSS priors unset.
Block MakeBlock(double relief_m, uint32_t seed = 3, int strips = 2, int per_strip = 6) {
  Block b;
  testing::SyntheticSurvey s;
  s.texture_px = 64;  // pixels unused
  s.tilt_deg = 5;
  s.strips = strips;
  s.per_strip = per_strip;
  s.seed = seed;
  b.scene = testing::RenderSurvey(s, &b.truth);
  for (size_t i = 0; i < b.truth.size(); ++i) {
    b.scene.images[i].cam_from_world = b.truth[i];
    b.scene.images[i].pose_source = PoseSource::kDirect;
    b.scene.images[i].prior.valid = false;
    b.scene.images[i].t_s = 2.0 * static_cast<double>(i);
  }
  testing::MakeObservations(b.scene, 600, relief_m, seed, &b.points, &b.obs);
  b.scene.points.resize(b.points.size());
  for (size_t p = 0; p < b.points.size(); ++p) b.scene.points[p].xyz = b.points[p];
  return b;
}

Eigen::Vector3d Centroid(const std::vector<Eigen::Vector3d>& v) {
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& x : v) c += x;
  return c / static_cast<double>(v.size());
}

// Scale of the reconstructed points against the truth (RMS radius ratio).
double PointScale(const Block& b) {
  std::vector<Eigen::Vector3d> est;
  for (const auto& p : b.scene.points) est.push_back(p.xyz);
  const Eigen::Vector3d ce = Centroid(est), ct = Centroid(b.points);
  double num = 0, den = 0;
  for (size_t p = 0; p < est.size(); ++p) {
    num += (est[p] - ce).squaredNorm();
    den += (b.points[p] - ct).squaredNorm();
  }
  return std::sqrt(num / den);
}

// GNSS fixes that say the block is `scale` times its true size
// horizontally (about the centroid), at the true heights.
void ScaledFixes(Block* b, double scale, double sigma_m) {
  std::vector<Eigen::Vector3d> c;
  for (const auto& t : b->truth) c.push_back(CenterInWorld(t));
  const Eigen::Vector3d centroid = Centroid(c);
  for (size_t i = 0; i < c.size(); ++i) {
    Eigen::Vector3d d = c[i] - centroid;
    d.head<2>() *= scale;
    auto& prior = b->scene.images[i].prior;
    prior.valid = true;
    prior.position_in_world = centroid + d;
    prior.sigma_m = Eigen::Vector3d::Constant(sigma_m);
  }
}

// Distance along each true optical axis to the true points nearest it.
void TrueRanges(Block* b, double noise_m, double sigma_m, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, noise_m);
  const std::vector<char> used(b->scene.images.size(), 1), pts(b->points.size(), 1);
  const auto ground = GroundPointsUnderImages(b->scene, b->obs, used, pts, 12, 0.12);
  for (size_t i = 0; i < b->scene.images.size(); ++i) {
    ASSERT_FALSE(ground[i].empty()) << i;
    double depth = 0;
    for (int p : ground[i]) depth += (b->truth[i] * b->points[p]).z();
    b->scene.images[i].range_m = depth / ground[i].size() + n(rng);
    b->scene.images[i].range_sigma_m = sigma_m;
  }
}

BundleAdjustmentOptions Options() {
  BundleAdjustmentOptions o;
  o.refine_focal = o.refine_principal_point = o.refine_distortion = false;
  o.gnss_bias_knot_s = 0;
  o.max_iterations = 200;
  o.solver_threads = 1;
  return o;
}

BundleAdjustmentSummary Adjust(const BundleAdjustmentOptions& o, Block* b) {
  const std::vector<char> active(b->scene.images.size(), 1);
  const BundleAdjustmentSummary s = BundleAdjust(o, b->obs, active, b->scene.cameras, &b->scene);
  EXPECT_TRUE(s.success) << s.message;
  return s;
}

TEST(HeightPriors, GroundPointsAreTheNearestToThePrincipalPoint) {
  Block b = MakeBlock(2);
  const std::vector<char> used(b.scene.images.size(), 1), pts(b.points.size(), 1);
  const auto ground = GroundPointsUnderImages(b.scene, b.obs, used, pts, 5, 0.2);
  const Camera& cam = b.scene.cameras.begin()->second;
  for (size_t i = 0; i < ground.size(); ++i) {
    ASSERT_EQ(ground[i].size(), 5u);
    double worst_in = 0, best_out = 1e9;
    for (const auto& o : b.obs) {
      if (o.image_idx != static_cast<int>(i)) continue;
      const double d = (o.pixel - Eigen::Vector2d(cam.cx, cam.cy)).norm();
      const bool in = std::find(ground[i].begin(), ground[i].end(), o.point_idx) != ground[i].end();
      if (in)
        worst_in = std::max(worst_in, d);
      else
        best_out = std::min(best_out, d);
    }
    EXPECT_LE(worst_in, best_out) << i;
  }
  // An unused image gets none.
  std::vector<char> not0 = used;
  not0[0] = 0;
  EXPECT_TRUE(GroundPointsUnderImages(b.scene, b.obs, not0, pts, 5, 0.2)[0].empty());
}

TEST(HeightPriors, RangeFinderFixesTheScaleTheGnssGotWrong) {
  // The fixes say 5 % larger; every camera height is right, so a scaled
  // block with its ground shifted down fits them as well as the truth.
  auto run = [](bool with_range, BundleAdjustmentSummary* summary) {
    Block b = MakeBlock(4);
    ScaledFixes(&b, 1.05, 0.5);
    TrueRanges(&b, 0.03, 0.05, 11);
    BundleAdjustmentOptions o = Options();
    o.use_range_prior = with_range;
    *summary = Adjust(o, &b);
    return PointScale(b);
  };
  BundleAdjustmentSummary with, without;
  const double s_with = run(true, &with), s_without = run(false, &without);
  std::printf("point scale with range %.5f, without %.5f\n", s_with, s_without);
  EXPECT_EQ(with.num_range_priors, 12);
  EXPECT_EQ(without.num_range_priors, 0);
  EXPECT_GT(s_without, 1.03);  // the error is there without the range
  // and nearly gone with it: the fixes, 2 sigma off each, still pull a
  // little against the ranges, widened by the relief under the points.
  EXPECT_NEAR(s_with, 1.0, 0.005);
  EXPECT_LT(with.range_residual_rms_m, 0.2);
}

TEST(HeightPriors, RelativeAltitudeFixesTheScaleUpToItsOffset) {
  auto run = [](bool with_relative) {
    Block b = MakeBlock(0.5);
    ScaledFixes(&b, 1.05, 1.5);
    for (size_t i = 0; i < b.truth.size(); ++i)
      if (with_relative)
        b.scene.images[i].prior.relative_altitude_m = CenterInWorld(b.truth[i]).z() - 0.25;
    BundleAdjustmentOptions o = Options();
    // Take-off on the mapped ground: with the default 1 m offset sigma the
    // relative altitude fixes the scale only to ~2.5 % at 40 m.
    o.relative_altitude_offset_sigma_m = 0.2;
    Adjust(o, &b);
    return PointScale(b);
  };
  const double s_with = run(true), s_without = run(false);
  std::printf("point scale with relative altitude %.5f, without %.5f\n", s_with, s_without);
  EXPECT_GT(s_without, 1.03);
  EXPECT_LT(std::abs(s_with - 1), 0.01);
}

TEST(HeightPriors, KnownGroundHeightFixesTheScale) {
  auto run = [](std::optional<double> ground_up) {
    Block b = MakeBlock(1);
    ScaledFixes(&b, 1.05, 1.5);
    BundleAdjustmentOptions o = Options();
    o.ground_up_m = ground_up;
    o.ground_up_sigma_m = 0.2;
    const auto s = Adjust(o, &b);
    if (ground_up) EXPECT_GT(s.num_ground_up_priors, 0);
    return PointScale(b);
  };
  // Points are uniform in [0, 1] m: the mean ground is at 0.5 m.
  const double s_with = run(0.5), s_without = run(std::nullopt);
  std::printf("point scale with ground height %.5f, without %.5f\n", s_with, s_without);
  EXPECT_GT(s_without, 1.03);
  EXPECT_LT(std::abs(s_with - 1), 0.01);
}

TEST(HeightPriors, DatumUncertaintyCountsTheRangeFinder) {
  Block b = MakeBlock(2);
  ScaledFixes(&b, 1.0, 1.5);
  b.scene.ground_up_m = 1.0;
  const std::vector<char> reg(b.scene.images.size(), 1);
  BundleAdjustmentOptions o = Options();
  const DatumUncertainty gnss_only = EstimateDatumUncertainty({}, o, b.scene, reg, "test");
  TrueRanges(&b, 0.0, 0.05, 1);
  const DatumUncertainty ranged = EstimateDatumUncertainty({}, o, b.scene, reg, "test");
  ASSERT_TRUE(gnss_only.valid && ranged.valid);
  EXPECT_EQ(gnss_only.scale_sigma_range, 0);
  EXPECT_EQ(ranged.ranged_images, 12);
  // 12 ranges of 40 m at 5 cm: 0.05 / 40 / sqrt(12) = 0.036 %.
  EXPECT_NEAR(ranged.scale_sigma_range, 0.05 / 39 / std::sqrt(12.0), 0.0001);
  EXPECT_LT(ranged.scale_sigma, gnss_only.scale_sigma / 10);
  EXPECT_NE(ranged.ScaleSourcesBrief().find("range finder"), std::string::npos);
  o.use_range_prior = false;
  EXPECT_EQ(EstimateDatumUncertainty({}, o, b.scene, reg, "test").scale_sigma_range, 0);
}

// The reported scale uncertainty covers the true scale error: consumer
// GNSS (white + bias correlated over 60 s) drawn as the adjustment models
// it, on 10 seeds; the true error must lie within the 95 % bound (1.96
// sigma) in at least 9, and the bound must not be grossly inflated.
TEST(HeightPriors, ScaleUncertaintyIsCalibratedOverSeeds) {
  int covered = 0;
  double sum_z2 = 0;
  const int seeds = 10;
  for (int seed = 1; seed <= seeds; ++seed) {
    Block b = MakeBlock(3, 100 + seed, 3, 6);
    BundleAdjustmentOptions o = Options();
    o.gnss_sigma_m = 1.5;
    o.gnss_sigma_v_m = 3.0;
    o.gnss_bias_knot_s = 10;
    const double f = o.gnss_bias_fraction, white = GnssWhiteFraction(o);
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01(0, 1);
    const Eigen::Vector3d sigma(1.5, 1.5, 3.0);
    // Gauss-Markov bias at 2 s steps, stationary with sigma f * sigma.
    const double phi = std::exp(-2.0 / o.gnss_bias_tau_s);
    Eigen::Vector3d bias(n01(rng), n01(rng), n01(rng));
    bias = bias.cwiseProduct(f * sigma);
    for (size_t i = 0; i < b.truth.size(); ++i) {
      if (i > 0) {
        const Eigen::Vector3d w(n01(rng), n01(rng), n01(rng));
        bias = phi * bias + std::sqrt(1 - phi * phi) * w.cwiseProduct(f * sigma);
      }
      const Eigen::Vector3d e(n01(rng), n01(rng), n01(rng));
      auto& prior = b.scene.images[i].prior;
      prior.valid = true;
      prior.position_in_world = CenterInWorld(b.truth[i]) + bias + white * e.cwiseProduct(sigma);
      // Without accuracy columns: the options' sigmas apply.
    }
    for (auto& o2 : b.obs) o2.pixel += 0.3 * Eigen::Vector2d(n01(rng), n01(rng));
    Adjust(o, &b);
    b.scene.ground_up_m = 1.5;
    const std::vector<char> reg(b.scene.images.size(), 1);
    const DatumUncertainty u = EstimateDatumUncertainty({}, o, b.scene, reg, "default");
    ASSERT_TRUE(u.valid);
    const double err = PointScale(b) - 1;
    const double z = err / u.scale_sigma;
    sum_z2 += z * z;
    covered += std::abs(err) <= 1.96 * u.scale_sigma ? 1 : 0;
    std::printf("seed %d: true scale error %+.3f %%, reported sigma %.3f %% (z %+.2f)\n", seed,
                100 * err, 100 * u.scale_sigma, z);
  }
  const double rms_z = std::sqrt(sum_z2 / seeds);
  std::printf("covered %d of %d, RMS z %.2f\n", covered, seeds, rms_z);
  EXPECT_GE(covered, 9);
  EXPECT_GT(rms_z, 0.3);  // a bound ten times too wide would cover everything
}

}  // namespace
}  // namespace evortho
