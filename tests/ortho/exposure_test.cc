#include "ortho/exposure.h"

#include <random>

#include <gtest/gtest.h>

#include "core/error.h"

namespace evortho {
namespace {

// Frames on a strip, each overlapping its next two neighbours; the scene
// radiance in an overlap is random, frame k records it times true_gain[k].
std::vector<OverlapStats> SyntheticOverlaps(const std::vector<double>& true_gain,
                                            int channels, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> radiance(60, 180);
  std::vector<OverlapStats> out;
  const int n = static_cast<int>(true_gain.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < std::min(n, i + 3); ++j) {
      OverlapStats o;
      o.i = i;
      o.j = j;
      o.n = 500;
      for (int c = 0; c < channels; ++c) {
        const double r = radiance(rng) * (1 + 0.1 * c);
        o.sum_i[c] = o.n * r * true_gain[i];
        o.sum_j[c] = o.n * r * true_gain[j];
      }
      out.push_back(o);
    }
  return out;
}

TEST(Exposure, RecoversSyntheticGainsUpToScale) {
  const std::vector<double> truth = {1.0, 0.7, 1.3, 0.9, 1.1, 0.6, 1.4, 1.0};
  ExposureOptions opt;
  const ExposureSummary s = SolveGains(opt, 8, 3, SyntheticOverlaps(truth, 3, 1));
  ASSERT_EQ(s.gains.size(), 8u);
  EXPECT_EQ(s.num_overlaps, 13);
  for (int c = 0; c < 3; ++c) {
    // Compensated exposure g_k * truth_k is the same for every frame.
    const double ref = s.gains[0][c] * truth[0];
    for (int k = 0; k < 8; ++k) EXPECT_NEAR(s.gains[k][c] * truth[k] / ref, 1.0, 0.02) << k;
    // The prior keeps the mean exposure near the input's.
    EXPECT_NEAR(ref, 1.0, 0.15);
  }
  EXPECT_GT(s.rms_step_before, 10);
  EXPECT_LT(s.rms_step_after, 0.1 * s.rms_step_before);
}

TEST(Exposure, EqualExposuresGiveUnitGains) {
  const std::vector<double> truth(5, 1.0);
  const ExposureSummary s = SolveGains(ExposureOptions(), 5, 1, SyntheticOverlaps(truth, 1, 2));
  for (const auto& g : s.gains) EXPECT_NEAR(g[0], 1.0, 1e-9);
}

TEST(Exposure, FramesWithoutOverlapKeepUnitGain) {
  std::vector<OverlapStats> ov = SyntheticOverlaps({1.0, 0.5}, 1, 3);
  const ExposureSummary s = SolveGains(ExposureOptions(), 4, 1, ov);  // 2, 3 isolated
  EXPECT_NEAR(s.gains[2][0], 1.0, 1e-9);
  EXPECT_NEAR(s.gains[3][0], 1.0, 1e-9);
  // One overlap only: the prior on the gains biases the ratio slightly.
  EXPECT_NEAR(s.gains[0][0] / s.gains[1][0], 0.5, 0.03);
  // Zero overlap at all: unit gains, no crash.
  const ExposureSummary none = SolveGains(ExposureOptions(), 3, 1, {});
  for (const auto& g : none.gains) EXPECT_DOUBLE_EQ(g[0], 1.0);
}

TEST(Exposure, BadOptions) {
  ExposureOptions bad;
  bad.sigma_n = 0;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_THROW(SolveGains(bad, 2, 1, {}), Error);
}

}  // namespace
}  // namespace evortho
