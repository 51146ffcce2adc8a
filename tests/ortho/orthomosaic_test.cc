#include "ortho/orthomosaic.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <utility>

#include <gtest/gtest.h>

#include "core/error.h"
#include "io/geotiff.h"
#include "ortho/ortho_internal.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::MakeSyntheticScene;
using testing::SmallOptions;
using testing::SyntheticSceneOptions;
using testing::TextureAt;

// Mean absolute difference between the mosaic and the true texture over the
// covered pixels (alpha > 0).
double MeanErrorVsTruth(const std::string& path, int64_t* covered) {
  GeoRaster r = GeoRaster::Open(path);
  const RasterInfo& info = r.info();
  const cv::Mat m = r.ReadAll();
  const int ch = m.channels() - 1;
  double sum = 0;
  int64_t n = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const uchar* p = m.ptr<uchar>(y) + x * m.channels();
      if (p[ch] == 0) continue;
      const Eigen::Vector2d en = info.GeoFromPixel(x + 0.5, y + 0.5);
      for (int c = 0; c < ch; ++c) sum += std::abs(p[c] - TextureAt(en.x(), en.y(), c));
      n += ch;
    }
  *covered = n / ch;
  return n ? sum / n : 1e9;
}

TEST(Orthomosaic, MatchesTruthAndIsGeoreferenced) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.k1 = -0.05;  // exercises the distortion model
  const Scene scene = MakeSyntheticScene(so);
  const std::string out = dir.Join("ortho.tif");
  const OrthoSummary s = BuildOrthomosaic(SmallOptions(), scene, out);
  EXPECT_EQ(s.epsg, 32614);
  EXPECT_EQ(s.bands, 4);
  EXPECT_EQ(s.num_frames_used, 6);
  const RasterInfo info = ReadRasterInfo(out);
  EXPECT_EQ(info.epsg, 32614);
  EXPECT_EQ(info.bands, 4);
  EXPECT_TRUE(info.has_alpha);
  EXPECT_EQ(info.block_width, 128);
  EXPECT_EQ(info.compression, "DEFLATE");
  EXPECT_DOUBLE_EQ(info.geotransform[1], 0.2);
  EXPECT_DOUBLE_EQ(info.geotransform[5], -0.2);
  int64_t covered = 0;
  const double err = MeanErrorVsTruth(out, &covered);
  EXPECT_LT(err, 3.0);
  EXPECT_EQ(covered, s.covered_pixels);
  // Covered area ~ union of the footprints: 3x2 frames 18/14 m apart, each
  // 2*30*tan(35 deg) = 42 m wide, 31.5 m tall (pinhole, k1 widens slightly).
  const double area_m2 = covered * 0.04;
  EXPECT_GT(area_m2, (42 + 36) * (31.5 + 14) * 0.97);
  EXPECT_LT(area_m2, (42 + 36) * (31.5 + 14) * 1.10);
}

TEST(Orthomosaic, BicubicMatchesTruth) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  so.cols = 2;
  OrthoOptions o = SmallOptions();
  o.interpolation = OrthoInterpolation::kBicubic;
  BuildOrthomosaic(o, MakeSyntheticScene(so), dir.Join("c.tif"));
  int64_t covered = 0;
  EXPECT_LT(MeanErrorVsTruth(dir.Join("c.tif"), &covered), 3.0);
  EXPECT_GT(covered, 10000);
}

TEST(Orthomosaic, ZeroOverlapStillBuilds) {
  // Frames 200 m apart: no overlap, exposure gains stay 1, two islands.
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  so.cols = 2;
  so.spacing_x_m = 200;
  so.gains = {1.0, 0.7};
  OrthoOptions o = SmallOptions();
  o.resolution_m = 0.5;
  const OrthoSummary s = BuildOrthomosaic(o, MakeSyntheticScene(so), dir.Join("z.tif"));
  EXPECT_EQ(s.exposure.num_overlaps, 0);
  for (const auto& g : s.exposure.gains) EXPECT_DOUBLE_EQ(g[0], 1.0);
  EXPECT_GT(s.num_empty_tiles, 0);
  EXPECT_GT(s.covered_pixels, 2 * 0.9 * (42 * 31.5) / 0.25);
}

TEST(Orthomosaic, GrayInputGivesGrayAlpha) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.gray = true;
  so.rows = 1;
  so.cols = 2;
  const OrthoSummary s =
      BuildOrthomosaic(SmallOptions(), MakeSyntheticScene(so), dir.Join("g.tif"));
  EXPECT_EQ(s.bands, 2);
  const RasterInfo info = ReadRasterInfo(dir.Join("g.tif"));
  EXPECT_EQ(info.bands, 2);
  EXPECT_EQ(info.color_interp[0], "Gray");
  EXPECT_TRUE(info.has_alpha);
}

TEST(Orthomosaic, TileSizeDoesNotChangeTheMosaic) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.gains = {1.0, 0.8, 1.15, 0.9, 1.05, 0.85};
  const Scene scene = MakeSyntheticScene(so);
  OrthoOptions a = SmallOptions();
  a.tile_size = 64;
  OrthoOptions b = SmallOptions();
  b.tile_size = 256;
  BuildOrthomosaic(a, scene, dir.Join("a.tif"));
  BuildOrthomosaic(b, scene, dir.Join("b.tif"));
  const cv::Mat ma = GeoRaster::Open(dir.Join("a.tif")).ReadAll();
  const cv::Mat mb = GeoRaster::Open(dir.Join("b.tif")).ReadAll();
  ASSERT_EQ(ma.size(), mb.size());
  EXPECT_LE(cv::norm(ma, mb, cv::NORM_INF), 1.0);
}

// testing::MeanSeamStep of an RGB mosaic, which must have seams to measure.
double MeanSeamStep(const std::string& mosaic, const std::string& labels) {
  int64_t pairs = 0;
  const double step = testing::MeanSeamStep(mosaic, labels, &pairs);
  EXPECT_GT(3 * pairs, 100);
  return step;
}

TEST(Orthomosaic, ExposureAndBlendingRemoveSeams) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.gains = {1.0, 0.75, 1.2, 0.85, 1.1, 0.8};
  const Scene scene = MakeSyntheticScene(so);
  OrthoOptions raw = SmallOptions();
  raw.exposure.enabled = false;
  raw.blend.mode = BlendMode::kNone;
  raw.labels_path = dir.Join("la.tif");
  BuildOrthomosaic(raw, scene, dir.Join("a.tif"));
  OrthoOptions fixed = SmallOptions();
  fixed.labels_path = dir.Join("lb.tif");
  BuildOrthomosaic(fixed, scene, dir.Join("b.tif"));
  OrthoOptions feather = fixed;
  feather.blend.mode = BlendMode::kFeather;
  feather.labels_path = dir.Join("lc.tif");
  BuildOrthomosaic(feather, scene, dir.Join("c.tif"));
  const double before = MeanSeamStep(dir.Join("a.tif"), dir.Join("la.tif"));
  const double after = MeanSeamStep(dir.Join("b.tif"), dir.Join("lb.tif"));
  const double after_feather = MeanSeamStep(dir.Join("c.tif"), dir.Join("lc.tif"));
  std::printf("seam step: none %.2f, multiband+gains %.2f, feather+gains %.2f\n", before, after,
              after_feather);
  EXPECT_GT(before, 10);
  EXPECT_LT(after, before / 3);
  EXPECT_LT(after_feather, before / 3);
}

TEST(Orthomosaic, SideOutputs) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  OrthoOptions o = SmallOptions();
  o.preview_path = dir.Join("p.png");
  o.preview_max_px = 100;
  o.footprints_geojson_path = dir.Join("f.geojson");
  o.seamlines_geojson_path = dir.Join("s.geojson");
  o.geotiff.overview_factors = {2, 4};
  BuildOrthomosaic(o, MakeSyntheticScene(so), dir.Join("m.tif"));
  EXPECT_EQ(ReadRasterInfo(dir.Join("m.tif")).overview_count, 2);
  const std::string f = testing::ReadTextFile(dir.Join("f.geojson"));
  EXPECT_NE(f.find("\"Polygon\""), std::string::npos);
  EXPECT_NE(f.find("EPSG::32614"), std::string::npos);
  const std::string s = testing::ReadTextFile(dir.Join("s.geojson"));
  EXPECT_NE(s.find("MultiLineString"), std::string::npos);
  const RasterInfo p = ReadRasterInfo(dir.Join("p.png"));
  EXPECT_LE(std::max(p.width, p.height), 100);
  EXPECT_EQ(p.bands, 4);
}

TEST(Orthomosaic, CloudOptimizedOutput) {
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  so.cols = 2;
  OrthoOptions o = SmallOptions();
  o.resolution_m = 0.1;
  o.geotiff.cog = true;
  BuildOrthomosaic(o, MakeSyntheticScene(so), dir.Join("c.tif"));
  const RasterInfo info = ReadRasterInfo(dir.Join("c.tif"));
  EXPECT_EQ(info.layout, "COG");
  EXPECT_GE(info.overview_count, 1);
  EXPECT_TRUE(info.has_alpha);
}

TEST(Orthomosaic, ProjectionRoundTrip) {
  // cell -> world (surface) -> frame pixel -> ray -> surface -> cell.
  SyntheticSceneOptions so;
  so.k1 = -0.08;
  so.yaw_deg = 30;
  so.ground_up_m = 5;
  const Scene scene = MakeSyntheticScene(so);
  using namespace ortho_internal;
  OrthoGrid grid;
  grid.site = scene.site;
  grid.res = 0.1;
  const Eigen::Vector3d o = scene.site.UtmFromEnu(Eigen::Vector3d(-10, 10, 5));
  grid.x0 = o.x();
  grid.y0 = o.y();
  grid.width = grid.height = 200;
  grid.h_ref = scene.site.origin().alt_m + 5;
  const Surface surface = Surface::Plane(5.0);
  const cv::Rect region(0, 0, 200, 200);
  cv::Mat x, y, zr;
  grid.EnuField(region, &x, &y, &zr);
  cv::Mat z(region.size(), CV_64F, cv::Scalar(5.0));
  FrameInfo f;
  const Image& im = scene.images[0];
  f.camera = &scene.cameras.at(1);
  f.R = im.cam_from_world.rotation.toRotationMatrix();
  f.t = im.cam_from_world.translation;
  f.center = CenterInWorld(im.cam_from_world);
  cv::Mat mx, my, score;
  ProjectRegion(f, x, y, z, 0, &mx, &my, &score);
  int checked = 0;
  double worst = 0;
  const Rigid3d world_from_cam = im.cam_from_world.Inverse();
  for (int r = 0; r < 200; r += 9)
    for (int c = 0; c < 200; c += 9) {
      if (mx.at<float>(r, c) < 0) continue;
      const Eigen::Vector3d ray =
          world_from_cam.rotation *
          f.camera->CamFromImg(Eigen::Vector2d(mx.at<float>(r, c), my.at<float>(r, c)));
      const double t = (5.0 - f.center.z()) / ray.z();
      const Eigen::Vector3d p = f.center + t * ray;
      const Eigen::Vector3d u = scene.site.UtmFromEnu(p);
      const Eigen::Vector2d px = grid.PixelOfUtm(u.x(), u.y());
      worst = std::max(worst, (px - Eigen::Vector2d(c, r)).norm());
      ++checked;
    }
  EXPECT_GT(checked, 200);
  // float image coordinates (~1e-4 px at 320 px) times GSD/res ~ 1.
  EXPECT_LT(worst, 0.01);
}

TEST(Orthomosaic, BadInputs) {
  testing::TempDir dir;
  Scene scene = MakeSyntheticScene(SyntheticSceneOptions());
  for (auto& im : scene.images) im.pose_source = PoseSource::kNone;
  EXPECT_THROW(BuildOrthomosaic(SmallOptions(), scene, dir.Join("x.tif")), Error);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  OrthoOptions bad = SmallOptions();
  bad.tile_size = 100;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
  EXPECT_THROW(
      BuildOrthomosaic(bad, MakeSyntheticScene(SyntheticSceneOptions()), dir.Join("y.tif")), Error);
}

}  // namespace
}  // namespace evortho
