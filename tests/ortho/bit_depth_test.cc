// Bit depth and band count of the orthomosaic (issue 21 item 4): 16-bit
// frames give a UInt16 GeoTIFF whose values follow the true texture without
// 8-bit quantisation, gray frames give one band + alpha, gains are the same
// whatever the depth, and a scene mixing depths is refused naming a frame.
#include <cmath>
#include <cstdio>
#include <set>
#include <string>

#include <gtest/gtest.h>

#include "core/error.h"
#include "io/geotiff.h"
#include "ortho/ortho_internal.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::MakeSyntheticScene;
using testing::SmallOptions;
using testing::SyntheticSceneOptions;
using testing::TextureAt;

// The texture spans about [33, 223] (tests/ortho/synthetic_scene.cc).
constexpr double kTextureLo = 33, kTextureHi = 223;

// 16-bit scene whose texture [kTextureLo, kTextureHi] maps onto [lo, hi].
SyntheticSceneOptions Scene16(double lo, double hi, bool gray) {
  SyntheticSceneOptions so;
  so.gray = gray;
  so.sixteen_bit = true;
  so.value_scale = (hi - lo) / (kTextureHi - kTextureLo);
  so.value_offset = lo - kTextureLo * so.value_scale;
  return so;
}

// The truth of a cell in the sample values of `so` (gray = BT.601 weights,
// as the renderer).
double Truth(const SyntheticSceneOptions& so, double e, double n, int ch) {
  const double t =
      so.gray ? 0.114 * TextureAt(e, n, 0) + 0.587 * TextureAt(e, n, 1) + 0.299 * TextureAt(e, n, 2)
              : TextureAt(e, n, ch);
  return so.sixteen_bit ? so.value_offset + so.value_scale * t : t;
}

struct MosaicCheck {
  double mean_abs_error = 1e30;  // sample values, covered pixels
  int64_t covered = 0;
  size_t distinct_values = 0;  // of band 1 over the covered pixels
  bool alpha_binary = true;    // alpha only 0 or the type's maximum
  bool clear_outside = true;   // colour 0 where alpha is 0
};

MosaicCheck CheckMosaic(const std::string& path, const SyntheticSceneOptions& so) {
  GeoRaster r = GeoRaster::Open(path);
  const RasterInfo& info = r.info();
  const cv::Mat m = r.ReadAll();
  EXPECT_EQ(m.depth(), CV_16U);
  const int ch = m.channels() - 1;
  MosaicCheck out;
  double sum = 0;
  int64_t n = 0;
  std::set<int> values;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const uint16_t* p = m.ptr<uint16_t>(y) + x * m.channels();
      if (p[ch] != 0 && p[ch] != 65535) out.alpha_binary = false;
      if (p[ch] == 0) {
        for (int c = 0; c < ch; ++c) out.clear_outside &= p[c] == 0;
        continue;
      }
      ++out.covered;
      values.insert(p[0]);
      const Eigen::Vector2d en = info.GeoFromPixel(x + 0.5, y + 0.5);
      // File bands are RGB, memory BGR: ReadAll swapped them back.
      for (int c = 0; c < ch; ++c) sum += std::abs(p[c] - Truth(so, en.x(), en.y(), c));
      n += ch;
    }
  out.mean_abs_error = n ? sum / n : 1e30;
  out.distinct_values = values.size();
  std::printf("%s: mean |error| %.1f sample values (%.3f texture levels), %zu distinct values\n",
              path.c_str(), out.mean_abs_error, out.mean_abs_error / so.value_scale,
              out.distinct_values);
  return out;
}

TEST(OrthoBitDepth, SixteenBitColourStaysSixteenBitAndMatchesTruth) {
  testing::TempDir dir;
  const SyntheticSceneOptions so = Scene16(0, 65535, /*gray=*/false);  // the full range
  const Scene scene = MakeSyntheticScene(so);
  ASSERT_EQ(scene.images[0].pixels.type(), CV_16UC3);
  const std::string out = dir.Join("ortho16.tif");
  const OrthoSummary s = BuildOrthomosaic(SmallOptions(), scene, out);
  EXPECT_EQ(s.bits_per_sample, 16);
  EXPECT_EQ(s.bands, 4);
  const RasterInfo info = ReadRasterInfo(out);
  EXPECT_EQ(info.cv_depth, CV_16U);
  EXPECT_EQ(info.bands, 4);
  EXPECT_TRUE(info.has_alpha);
  EXPECT_TRUE(info.is_rgb);
  EXPECT_EQ(info.block_width, 128);  // tiled
  const MosaicCheck c = CheckMosaic(out, so);
  EXPECT_EQ(c.covered, s.covered_pixels);
  EXPECT_GT(c.covered, 50000);
  EXPECT_TRUE(c.alpha_binary);
  EXPECT_TRUE(c.clear_outside);
  // Within 1 texture level of the truth in 16-bit units (measured 0.34;
  // 8-bit mosaics are bounded by 3 with distortion); thousands of distinct
  // values, not 256.
  EXPECT_LT(c.mean_abs_error, 1.0 * so.value_scale);
  EXPECT_GT(c.distinct_values, 2000u);
}

TEST(OrthoBitDepth, NarrowThermalRangeGivesOneBandPlusAlphaWithoutQuantisation) {
  testing::TempDir dir;
  const SyntheticSceneOptions so = Scene16(20000, 24000, /*gray=*/true);
  const Scene scene = MakeSyntheticScene(so);
  ASSERT_EQ(scene.images[0].pixels.type(), CV_16UC1);
  const std::string out = dir.Join("thermal.tif");
  const OrthoSummary s = BuildOrthomosaic(SmallOptions(), scene, out);
  EXPECT_EQ(s.bits_per_sample, 16);
  EXPECT_EQ(s.bands, 2);
  const RasterInfo info = ReadRasterInfo(out);
  EXPECT_EQ(info.cv_depth, CV_16U);
  ASSERT_EQ(info.bands, 2);
  EXPECT_TRUE(info.has_alpha);
  EXPECT_EQ(info.color_interp[0], "Gray");
  const MosaicCheck c = CheckMosaic(out, so);
  EXPECT_EQ(c.covered, s.covered_pixels);
  EXPECT_TRUE(c.alpha_binary);
  // 4000 sample values span the texture: an 8-bit path (1/257) would leave
  // ~16 of them; the error bound is 1 texture level (~21 sample values;
  // measured 0.21).
  EXPECT_LT(c.mean_abs_error, 1.0 * so.value_scale);
  EXPECT_GT(c.distinct_values, 1000u);
}

TEST(OrthoBitDepth, GainsDoNotDependOnTheBitDepth) {
  // Same exposures in 8 and 16 bit (16 = 257 x 8, unquantised): the overlap
  // statistics are in 8-bit levels either way, so the gains agree.
  SyntheticSceneOptions so8;
  so8.gains = {1.0, 1.25, 0.85, 1.1, 0.95, 1.15};
  SyntheticSceneOptions so16 = so8;
  so16.sixteen_bit = true;
  so16.value_offset = 0;
  so16.value_scale = 257;
  testing::TempDir dir;
  const OrthoSummary a =
      BuildOrthomosaic(SmallOptions(), MakeSyntheticScene(so8), dir.Join("a.tif"));
  const OrthoSummary b =
      BuildOrthomosaic(SmallOptions(), MakeSyntheticScene(so16), dir.Join("b.tif"));
  ASSERT_EQ(a.exposure.gains.size(), 6u);
  ASSERT_EQ(b.exposure.gains.size(), 6u);
  for (size_t k = 0; k < 6; ++k)
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(a.exposure.gains[k][c], b.exposure.gains[k][c], 0.01);
  // Relative gains recover the exposures (frame 0 as the reference).
  for (size_t k = 1; k < 6; ++k)
    EXPECT_NEAR(b.exposure.gains[k][1] / b.exposure.gains[0][1], so8.gains[0] / so8.gains[k], 0.03);
  EXPECT_NEAR(a.exposure.rms_step_before, b.exposure.rms_step_before,
              0.05 * a.exposure.rms_step_before);
}

TEST(OrthoBitDepth, MixedDepthsAreRefusedNamingTheFrame) {
  SyntheticSceneOptions so;
  Scene scene = MakeSyntheticScene(so);
  scene.images[3].pixels.convertTo(scene.images[3].pixels, CV_16U, 257.0);
  OrthoSummary summary;
  std::vector<double> gsds;
  const auto frames =
      ortho_internal::CollectFrames(SmallOptions(), scene, Surface::Plane(0.0), &summary, &gsds);
  try {
    ortho_internal::MosaicDepth(scene, frames);
    FAIL() << "mixed depths accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), scene.images[3].name);
    EXPECT_NE(std::string(e.what()).find("16-bit"), std::string::npos) << e.what();
  }
  testing::TempDir dir;
  EXPECT_THROW(BuildOrthomosaic(SmallOptions(), scene, dir.Join("mixed.tif")), Error);
}

TEST(OrthoBitDepth, EightBitFramesStayByte) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.gray = true;
  const OrthoSummary s =
      BuildOrthomosaic(SmallOptions(), MakeSyntheticScene(so), dir.Join("gray8.tif"));
  EXPECT_EQ(s.bits_per_sample, 8);
  EXPECT_EQ(s.bands, 2);
  const RasterInfo info = ReadRasterInfo(dir.Join("gray8.tif"));
  EXPECT_EQ(info.cv_depth, CV_8U);
  EXPECT_EQ(info.bands, 2);
}

}  // namespace
}  // namespace evortho
