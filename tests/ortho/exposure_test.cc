#include "ortho/exposure.h"

#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "io/geotiff.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// Frames on a strip, each overlapping its next two neighbours; the scene
// radiance in an overlap is random, frame k records it times true_gain[k].
std::vector<OverlapStats> SyntheticOverlaps(const std::vector<double>& true_gain, int channels,
                                            unsigned seed) {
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

// ---------------------------------------------------------------- blocks

// Block statistics of frames on a 2 x 3 grid (lattice units: a frame spans
// lattice coordinates [-0.5, B - 0.5], neighbours are half a frame apart;
// the second row is rotated by 180 degrees, as on lawnmower lines). Frame k
// records radiance R times truth(k, gx, gy) at its lattice coordinates.
struct BlockScene {
  static constexpr int kFrames = 6;
  int B = 8;
  std::vector<double> scale, ax, ay;  // truth = scale (1 + ax u + ay v)
  double Truth(int k, double gx, double gy) const {
    const double c = 0.5 * (B - 1);
    return scale[k] * (1 + ax[k] * (gx - c) / c + ay[k] * (gy - c) / c);
  }
  // Lattice coordinates of world point (px, py) in frame k.
  Eigen::Vector2d InFrame(int k, double px, double py) const {
    const double x = px - (k % 3) * 0.5 * B, y = py - (k / 3) * 0.5 * B;
    return k / 3 ? Eigen::Vector2d(B - 1 - x, B - 1 - y) : Eigen::Vector2d(x, y);
  }
  bool Sees(const Eigen::Vector2d& g) const {
    return g.x() >= -0.5 && g.x() <= B - 0.5 && g.y() >= -0.5 && g.y() <= B - 0.5;
  }
};

BlockScene MakeBlockScene(unsigned seed) {
  BlockScene s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> grad(-0.15, 0.15), sc(0.7, 1.3);
  for (int k = 0; k < BlockScene::kFrames; ++k) {
    s.scale.push_back(sc(rng));
    s.ax.push_back(grad(rng));
    s.ay.push_back(grad(rng));
  }
  return s;
}

// Point-like bins (3 channels) at random world points seen by two frames, and
// their per-pair sums for SolveGains. `radiance` gets R of every bin.
void MakeBlockStats(const BlockScene& s, int num_points, unsigned seed,
                    std::vector<BlockOverlapStats>* bins, std::vector<OverlapStats>* pairs,
                    std::vector<cv::Scalar>* radiance) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> px(-0.5, 2 * s.B - 0.5), py(-0.5, 1.5 * s.B - 0.5),
      rad(60, 180);
  std::map<std::pair<int, int>, OverlapStats> sums;
  for (int p = 0; p < num_points; ++p) {
    const double x = px(rng), y = py(rng);
    cv::Scalar r;
    for (int c = 0; c < 3; ++c) r[c] = rad(rng);
    for (int i = 0; i < BlockScene::kFrames; ++i)
      for (int j = i + 1; j < BlockScene::kFrames; ++j) {
        const Eigen::Vector2d gi = s.InFrame(i, x, y), gj = s.InFrame(j, x, y);
        if (!s.Sees(gi) || !s.Sees(gj)) continue;
        BlockOverlapStats b;
        b.i = i;
        b.j = j;
        b.n = 4;
        for (int c = 0; c < 3; ++c) {
          b.mean_i[c] = r[c] * s.Truth(i, gi.x(), gi.y());
          b.mean_j[c] = r[c] * s.Truth(j, gj.x(), gj.y());
          b.gx_i[c] = gi.x();
          b.gy_i[c] = gi.y();
          b.gx_j[c] = gj.x();
          b.gy_j[c] = gj.y();
        }
        bins->push_back(b);
        radiance->push_back(r);
        OverlapStats& o = sums[{i, j}];
        o.i = i;
        o.j = j;
        o.n += b.n;
        o.sum_i += b.mean_i * b.n;
        o.sum_j += b.mean_j * b.n;
      }
  }
  for (const auto& [key, o] : sums) pairs->push_back(o);
}

TEST(ExposureBlocks, RecoversSyntheticGainFieldsUpToAWorldField) {
  // Overlaps only constrain ratios between frames: if h_k t_k = phi(world)
  // fits, so does any smooth world field phi (it looks like scene
  // illumination); the priors pick phi near the frames' mean truth. What is
  // recovered, and all seams need, is that the compensated frames agree
  // wherever they overlap.
  const BlockScene scene = MakeBlockScene(7);
  std::vector<BlockOverlapStats> bins;
  std::vector<OverlapStats> pairs;
  std::vector<cv::Scalar> radiance;
  MakeBlockStats(scene, 3000, 8, &bins, &pairs, &radiance);
  ExposureOptions opt;
  opt.mode = ExposureMode::kBlock;
  ExposureSummary s = SolveGains(opt, BlockScene::kFrames, 3, pairs);
  SolveBlockGains(opt, BlockScene::kFrames, 3, bins, &s);
  EXPECT_EQ(s.mode, "block");
  EXPECT_EQ(s.num_block_bins, static_cast<int>(bins.size()));
  ASSERT_EQ(s.block_gains.size(), 6u);
  for (int c = 0; c < 3; ++c) {
    // Compensated exposure e = g h truth of both frames at every bin.
    double worst = 0, sum = 0, ss = 0, ss_frame = 0;
    for (const auto& b : bins) {
      double e[2], e_frame[2];
      for (int side = 0; side < 2; ++side) {
        const int k = side ? b.j : b.i;
        const double gx = side ? b.gx_j[c] : b.gx_i[c], gy = side ? b.gy_j[c] : b.gy_i[c];
        ASSERT_FALSE(s.block_gains[k].empty());
        e_frame[side] = s.gains[k][c] * scene.Truth(k, gx, gy);
        e[side] = e_frame[side] * BlockGainAt(s.block_gains[k], gx, gy, c);
      }
      ss += std::pow(e[0] / e[1] - 1, 2);
      ss_frame += std::pow(e_frame[0] / e_frame[1] - 1, 2);
      worst = std::max(worst, std::abs(e[0] / e[1] - 1));
      sum += e[0] + e[1];
    }
    const double rms = std::sqrt(ss / bins.size()), rms_frame = std::sqrt(ss_frame / bins.size());
    std::printf("channel %d: relative step rms %.4f (per-frame gains %.4f), worst %.4f\n", c, rms,
                rms_frame, worst);
    EXPECT_LT(rms, 0.01) << "channel " << c;
    // Border half-blocks hold the border node's gain (no extrapolation).
    EXPECT_LT(worst, 0.1) << "channel " << c;
    EXPECT_GT(rms_frame, 0.05) << "channel " << c;    // per-frame gains leave steps
    EXPECT_NEAR(sum / (2 * bins.size()), 1.0, 0.15);  // the priors keep the mean exposure
  }
  EXPECT_GT(s.block_rms_before, 5);
  EXPECT_LT(s.block_rms_after, 0.1 * s.block_rms_before);
  EXPECT_LT(s.block_gain_min, 0.9);
  EXPECT_GT(s.block_gain_max, 1.1);
}

TEST(ExposureBlocks, UniformFramesKeepUnitBlockGains) {
  BlockScene scene = MakeBlockScene(3);
  for (int k = 0; k < BlockScene::kFrames; ++k) scene.ax[k] = scene.ay[k] = 0;
  std::vector<BlockOverlapStats> bins;
  std::vector<OverlapStats> pairs;
  std::vector<cv::Scalar> radiance;
  MakeBlockStats(scene, 1500, 4, &bins, &pairs, &radiance);
  ExposureOptions opt;
  opt.mode = ExposureMode::kBlock;
  ExposureSummary s = SolveGains(opt, BlockScene::kFrames, 3, pairs);
  SolveBlockGains(opt, BlockScene::kFrames, 3, bins, &s);
  // Per-frame gains already explain the data: block gains stay ~1 (within
  // 2 %: the per-frame solver's prior leaves ~1 % level errors, which a block
  // field with its mean held at 1 can only tilt against).
  EXPECT_GT(s.block_gain_min, 0.98);
  EXPECT_LT(s.block_gain_max, 1.02);
  // No bins: no block gains, no crash.
  ExposureSummary none = SolveGains(opt, 3, 1, {});
  SolveBlockGains(opt, 3, 1, {}, &none);
  EXPECT_EQ(none.num_block_bins, 0);
  for (const auto& m : none.block_gains) EXPECT_TRUE(m.empty());
}

TEST(ExposureBlocks, ApplyMatchesBlockGainAt) {
  cv::Mat lattice(4, 4, CV_32FC3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x)
      lattice.at<cv::Vec3f>(y, x) = cv::Vec3f(1 + 0.1f * x, 1 - 0.05f * y, 0.5f + 0.1f * (x + y));
  // 40 x 20 frame: node (x, y) at pixel (10 x + 4.5, 5 y + 2).
  EXPECT_NEAR(BlockGainAt(lattice, LatticeCoordinate(4.5, 40, 4), LatticeCoordinate(2, 20, 4), 0),
              1.0, 1e-6);
  EXPECT_NEAR(BlockGainAt(lattice, LatticeCoordinate(19.5, 40, 4), 1.5, 0), 1.15, 1e-6);
  EXPECT_NEAR(BlockGainAt(lattice, -3, -3, 2), 0.5, 1e-6);  // clamped to the corner node
  EXPECT_NEAR(BlockGainAt(lattice, 9, 9, 2), 1.1, 1e-6);
  cv::Mat mx(2, 3, CV_32F), my(2, 3, CV_32F);
  cv::Mat v(2, 3, CV_32FC3, cv::Scalar(100, 100, 100));
  const float xs[3] = {0.f, 17.25f, -1.f}, ys[2] = {3.f, 19.5f};
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c) {
      mx.at<float>(r, c) = xs[c];
      my.at<float>(r, c) = ys[r];
    }
  ApplyBlockGains(lattice, 40, 20, mx, my, &v);
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      for (int ch = 0; ch < 3; ++ch) {
        const double want = xs[c] < 0
                                ? 100.0
                                : 100.0 * BlockGainAt(lattice, LatticeCoordinate(xs[c], 40, 4),
                                                      LatticeCoordinate(ys[r], 20, 4), ch);
        EXPECT_NEAR(v.at<cv::Vec3f>(r, c)[ch], want, 1e-3) << r << " " << c << " " << ch;
      }
}

TEST(ExposureBlocks, BadOptions) {
  ExposureOptions bad;
  bad.blocks_per_side = 1;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_NE(why.find("blocks_per_side"), std::string::npos);
  bad = ExposureOptions();
  bad.block_smoothness = -1;
  EXPECT_FALSE(bad.Check(&why));
  ExposureSummary s;
  s.gains.assign(2, cv::Scalar::all(1));
  EXPECT_THROW(SolveBlockGains(bad, 2, 1, {}, &s), Error);
  EXPECT_EQ(ExposureModeFromName("block"), ExposureMode::kBlock);
  EXPECT_EQ(ExposureModeName(ExposureMode::kFrame), "frame");
  EXPECT_THROW(ExposureModeFromName("blocks"), Error);
}

// ------------------------------------------------------------ end to end

// Vignetting (1 - 0.35 r^2, r = 1 at the corners) and a left-right gradient
// different in every frame, on top of per-frame exposures.
testing::SyntheticSceneOptions VignettedScene() {
  testing::SyntheticSceneOptions so;
  so.gains = {1.0, 0.8, 1.15, 0.9, 1.05, 0.85};
  so.gain_field = [](int k, double u, double v) {
    const double slope[6] = {0.15, -0.12, 0.05, -0.18, 0.1, -0.06};
    return (1 - 0.35 * 0.5 * (u * u + v * v)) * (1 + slope[k % 6] * u);
  };
  return so;
}

OrthoOptions SmallOrtho(ExposureMode mode, bool enabled, BlendMode blend) {
  OrthoOptions o;
  o.resolution_m = 0.2;
  o.tile_size = 128;
  o.num_threads = 2;
  o.exposure.enabled = enabled;
  o.exposure.mode = mode;
  o.blend.mode = blend;
  return o;
}

// Seam steps [none, frame, block] of `scene` with blending `blend`, and the
// relative (gain) steps in `gain_steps`.
std::vector<double> SeamSteps(const Scene& scene, BlendMode blend, const std::string& dir,
                              std::vector<double>* gain_steps) {
  std::vector<double> steps;
  gain_steps->clear();
  for (int m = 0; m < 3; ++m) {
    OrthoOptions o = SmallOrtho(m == 2 ? ExposureMode::kBlock : ExposureMode::kFrame, m > 0, blend);
    const std::string name = dir + "/m" + std::to_string(m);
    o.labels_path = name + ".labels.tif";
    const OrthoSummary s = BuildOrthomosaic(o, scene, name + ".tif");
    EXPECT_EQ(s.exposure.mode, m == 2 ? "block" : "frame");
    int64_t pairs = 0;
    steps.push_back(testing::MeanSeamStep(name + ".tif", o.labels_path, &pairs));
    EXPECT_GT(pairs, 100);
    gain_steps->push_back(testing::MeanSeamStep(name + ".tif", o.labels_path, nullptr, true));
  }
  return steps;
}

TEST(ExposureBlocks, BlockGainsRemoveVignettingSeams) {
  testing::TempDir dir;
  const Scene scene = testing::MakeSyntheticScene(VignettedScene());
  std::vector<double> gnone, gmulti;
  const std::vector<double> none = SeamSteps(scene, BlendMode::kNone, dir.path(), &gnone);
  const std::vector<double> multi = SeamSteps(scene, BlendMode::kMultiband, dir.path(), &gmulti);
  std::printf(
      "vignetting seam step (none / frame / block gains): no blending %.2f / %.2f / %.2f, "
      "multiband %.2f / %.2f / %.2f\n",
      none[0], none[1], none[2], multi[0], multi[1], multi[2]);
  std::printf(
      "vignetting seam gain step (none / frame / block gains): no blending %.2f / %.2f / "
      "%.2f, multiband %.2f / %.2f / %.2f\n",
      gnone[0], gnone[1], gnone[2], gmulti[0], gmulti[1], gmulti[2]);
  EXPECT_GT(none[0], 10);
  EXPECT_LT(none[2], 0.6 * none[1]);
  EXPECT_LT(gnone[2], 0.5 * gnone[1]);
  EXPECT_LT(gmulti[2], 0.85 * gmulti[1]);
}

TEST(ExposureBlocks, PerFrameExposureNotWorseWithBlocks) {
  // The per-frame exposure case of orthomosaic_test (no spatial variation).
  testing::TempDir dir;
  testing::SyntheticSceneOptions so;
  so.gains = {1.0, 0.75, 1.2, 0.85, 1.1, 0.8};
  const Scene scene = testing::MakeSyntheticScene(so);
  std::vector<double> gnone, gmulti;
  const std::vector<double> none = SeamSteps(scene, BlendMode::kNone, dir.path(), &gnone);
  const std::vector<double> multi = SeamSteps(scene, BlendMode::kMultiband, dir.path(), &gmulti);
  std::printf(
      "per-frame exposure seam step (none / frame / block gains): no blending %.2f / %.2f / "
      "%.2f, multiband %.2f / %.2f / %.2f\n",
      none[0], none[1], none[2], multi[0], multi[1], multi[2]);
  EXPECT_LT(none[2], none[1] * 1.1 + 0.2);
  EXPECT_LT(multi[2], multi[1] * 1.1 + 0.2);
  EXPECT_LT(multi[2], multi[0] / 3);
}

TEST(ExposureBlocks, GrayFramesGetOneChannelLattices) {
  testing::TempDir dir;
  testing::SyntheticSceneOptions so = VignettedScene();
  so.gray = true;
  const Scene scene = testing::MakeSyntheticScene(so);
  const OrthoSummary s = BuildOrthomosaic(SmallOrtho(ExposureMode::kBlock, true, BlendMode::kNone),
                                          scene, dir.Join("g.tif"));
  EXPECT_EQ(s.bands, 2);
  ASSERT_EQ(s.exposure.block_gains.size(), 6u);
  for (const cv::Mat& m : s.exposure.block_gains) {
    ASSERT_FALSE(m.empty());
    EXPECT_EQ(m.type(), CV_32FC1);
    EXPECT_EQ(m.rows, 8);
    EXPECT_EQ(m.cols, 8);
  }
  // Vignetting darkens the frame corners: their relative gains exceed the
  // centre's in every frame.
  for (const cv::Mat& m : s.exposure.block_gains) {
    const float centre =
        0.25f * (m.at<float>(3, 3) + m.at<float>(3, 4) + m.at<float>(4, 3) + m.at<float>(4, 4));
    const float corners =
        0.25f * (m.at<float>(0, 0) + m.at<float>(0, 7) + m.at<float>(7, 0) + m.at<float>(7, 7));
    EXPECT_GT(corners, centre + 0.05f);
  }
  EXPECT_GT(s.exposure.block_rms_before, 2 * s.exposure.block_rms_after);
}

TEST(ExposureBlocks, TileSizeDoesNotChangeTheMosaic) {
  testing::TempDir dir;
  const Scene scene = testing::MakeSyntheticScene(VignettedScene());
  OrthoOptions a = SmallOrtho(ExposureMode::kBlock, true, BlendMode::kMultiband);
  a.tile_size = 64;
  OrthoOptions b = a;
  b.tile_size = 256;
  const OrthoSummary sa = BuildOrthomosaic(a, scene, dir.Join("a.tif"));
  BuildOrthomosaic(b, scene, dir.Join("b.tif"));
  EXPECT_GT(sa.exposure.block_gain_max - sa.exposure.block_gain_min, 0.1);
  const cv::Mat ma = GeoRaster::Open(dir.Join("a.tif")).ReadAll();
  const cv::Mat mb = GeoRaster::Open(dir.Join("b.tif")).ReadAll();
  ASSERT_EQ(ma.size(), mb.size());
  EXPECT_LE(cv::norm(ma, mb, cv::NORM_INF), 1.0);
}

}  // namespace
}  // namespace evortho
