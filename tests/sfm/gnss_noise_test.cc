#include "sfm/gnss_noise.h"

#include <random>

#include <gtest/gtest.h>

namespace evortho {
namespace {

// A lawnmower flight: 6 lines of 120 m at 6 m/s, 20 m apart, half-circle
// turns, one fix per 0.35 s, with white noise of the given sigma.
Scene Lawnmower(double sigma_h, double sigma_v, uint32_t seed, bool timed = true) {
  Scene scene;
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0, 1);
  const double v = 6, dt = 0.35;
  double t = 0;
  for (int line = 0; line < 6; ++line) {
    const double y = 20.0 * line;
    const bool east = line % 2 == 0;
    for (double s = 0; s <= 120; s += v * dt, t += dt) {
      Image im;
      im.name = std::to_string(scene.images.size());
      im.t_s = timed ? t : std::numeric_limits<double>::quiet_NaN();
      im.prior.valid = true;
      const double x = east ? s : 120 - s;
      im.prior.position_in_world =
          Eigen::Vector3d(x + sigma_h * n(rng), y + sigma_h * n(rng), 40 + sigma_v * n(rng));
      scene.images.push_back(im);
    }
    // Turn (half circle of radius 10 m) while the camera keeps shooting.
    for (double a = 0; a < M_PI; a += v * dt / 10, t += dt) {
      Image im;
      im.t_s = timed ? t : std::numeric_limits<double>::quiet_NaN();
      im.prior.valid = true;
      const double cx = east ? 120 : 0;
      const double x = cx + (east ? 1 : -1) * 10 * std::sin(a);
      im.prior.position_in_world =
          Eigen::Vector3d(x + sigma_h * n(rng), y + 10 - 10 * std::cos(a) + sigma_h * n(rng),
                          40 + sigma_v * n(rng));
      scene.images.push_back(im);
    }
  }
  return scene;
}

TEST(GnssNoise, RecoversWhiteNoiseFromRtkToConsumerLevels) {
  for (const auto& [h, v] :
       std::vector<std::pair<double, double>>{{0.02, 0.04}, {0.3, 0.6}, {1.5, 3.0}}) {
    for (uint32_t seed : {1u, 2u, 3u}) {
      const GnssNoiseEstimate e = EstimateGnssNoise(GnssNoiseOptions(), Lawnmower(h, v, seed));
      ASSERT_TRUE(e.valid);
      EXPECT_NEAR(e.sigma_h_m, h, 0.2 * h) << h << " seed " << seed;
      EXPECT_NEAR(e.sigma_v_m, v, 0.2 * v) << v << " seed " << seed;
      EXPECT_EQ(e.images_with_claimed_accuracy, 0);
    }
  }
  // Without times the order stands in for time (equal spacing here).
  const GnssNoiseEstimate e = EstimateGnssNoise(GnssNoiseOptions(), Lawnmower(0.3, 0.6, 4, false));
  ASSERT_TRUE(e.valid);
  EXPECT_NEAR(e.sigma_h_m, 0.3, 0.06);
}

TEST(GnssNoise, NoiseFreeTrackGivesTheFloorAndShortTracksNoEstimate) {
  const GnssNoiseEstimate e = EstimateGnssNoise(GnssNoiseOptions(), Lawnmower(0, 0, 1));
  ASSERT_TRUE(e.valid);
  // The turns' curvature is what is left: well under RTK noise.
  EXPECT_LT(e.sigma_h_m, 0.01);
  Scene few = Lawnmower(0.02, 0.04, 1);
  few.images.resize(12);
  EXPECT_FALSE(EstimateGnssNoise(GnssNoiseOptions(), few).valid);
  GnssNoiseOptions bad;
  bad.window = 4;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
}

}  // namespace
}  // namespace evortho
