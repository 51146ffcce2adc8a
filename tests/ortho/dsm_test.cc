#include "ortho/dsm.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "core/error.h"
#include "io/geotiff.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// Ground: a tilted plane with a 6 m high box (a "building"), in ENU.
double TrueUp(double x, double y) {
  const double base = 2.0 + 0.02 * x - 0.01 * y;
  return (std::abs(x - 5) < 6 && std::abs(y + 3) < 5) ? base + 6 : base;
}

Scene SceneWithPoints(int n, unsigned seed, double outlier_fraction) {
  Scene scene;
  scene.site = testing::SyntheticSite();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-30, 30);
  std::uniform_real_distribution<double> coin(0, 1);
  for (int i = 0; i < n; ++i) {
    Point3D p;
    const double x = u(rng), y = u(rng);
    double z = TrueUp(x, y);
    if (coin(rng) < outlier_fraction) z += 40;  // gross SfM outlier
    p.xyz = Eigen::Vector3d(x, y, z);
    scene.points.push_back(p);
  }
  return scene;
}

TEST(Dsm, FromPointsRecoversTheSurface) {
  const Scene scene = SceneWithPoints(20000, 1, 0.02);
  DsmOptions opt;
  opt.cell_m = 1.0;
  opt.smoothing_cells = 0.5;
  DsmSummary s;
  const HeightGrid g = BuildDsmFromPoints(opt, scene, &s);
  EXPECT_EQ(s.num_points, 20000);
  EXPECT_GT(s.cells_with_points, 3000);
  int checked = 0, good = 0;
  for (double x = -25; x <= 25; x += 2.3)
    for (double y = -25; y <= 25; y += 2.3) {
      // Away from the box edges (gridding smooths steps over ~1 cell).
      if (std::abs(std::abs(x - 5) - 6) < 2 || std::abs(std::abs(y + 3) - 5) < 2) continue;
      const Eigen::Vector3d u = scene.site.UtmFromEnu(Eigen::Vector3d(x, y, 0));
      const double h = g.HeightAt(u.x(), u.y());
      const double expected = scene.site.UtmFromEnu(Eigen::Vector3d(x, y, TrueUp(x, y))).z();
      ++checked;
      good += std::abs(h - expected) < 0.3;
    }
  EXPECT_GT(checked, 200);
  EXPECT_GT(good, 0.97 * checked);
}

// Height error of the grid at ENU (x, y) against TrueUp.
double ErrorAt(const HeightGrid& g, const Scene& scene, double x, double y) {
  const Eigen::Vector3d u = scene.site.UtmFromEnu(Eigen::Vector3d(x, y, 0));
  const double expected = scene.site.UtmFromEnu(Eigen::Vector3d(x, y, TrueUp(x, y))).z();
  return g.HeightAt(u.x(), u.y()) - expected;
}

// The box's edges stay steps: every point farther than one cell from an edge
// has the roof or ground height (within 0.3 m), for the default gridding
// (median filter, no smoothing) and the nearest / lowest fills. Gaussian
// smoothing (sigma 1 cell, the former default) turns the 6 m step into a ramp
// that misses this by far.
TEST(Dsm, BoxFromPointsKeepsItsEdgeWithinOneCell) {
  const Scene scene = SceneWithPoints(20000, 5, 0.02);
  auto edge_errors = [&](const DsmOptions& opt, double* cell) {
    DsmSummary s;
    const HeightGrid g = BuildDsmFromPoints(opt, scene, &s);
    *cell = s.cell_m;
    int checked = 0, bad = 0;
    for (double x = -25; x <= 25; x += 0.37)
      for (double y = -25; y <= 25; y += 0.41) {
        // Distance from the box outline (|x - 5| < 6, |y + 3| < 5).
        const double dx = std::abs(x - 5) - 6, dy = std::abs(y + 3) - 5;
        const double d = (dx < 0 && dy < 0) ? std::min(-dx, -dy)
                                            : std::hypot(std::max(dx, 0.0), std::max(dy, 0.0));
        if (d <= s.cell_m || d > 3 * s.cell_m) continue;  // the band next to the edges
        ++checked;
        bad += std::abs(ErrorAt(g, scene, x, y)) > 0.3;
      }
    EXPECT_GT(checked, 800);
    return static_cast<double>(bad) / std::max(1, checked);
  };
  double cell = 0;
  DsmOptions opt;  // defaults
  EXPECT_LT(edge_errors(opt, &cell), 0.01);
  EXPECT_NEAR(cell, 2 * 60 / std::sqrt(20000.0), 0.05);  // auto: 2 point spacings
  opt.fill = DsmFill::kNearest;
  EXPECT_LT(edge_errors(opt, &cell), 0.01);
  opt.fill = DsmFill::kLowest;
  EXPECT_LT(edge_errors(opt, &cell), 0.01);
  DsmOptions gauss;
  gauss.smoothing_cells = 1.0;
  gauss.median_filter_cells = 0;
  EXPECT_GT(edge_errors(gauss, &cell), 0.2);
}

// A roof matched by only a few points among dense ground points survives
// when its cells support each other (and holes take the nearest cell's
// height: push-pull would average the roof with the ground around it),
// while lone spikes do not.
TEST(Dsm, SparseRoofSurvivesSpikesDoNot) {
  Scene scene;
  scene.site = testing::SyntheticSite();
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> u(-30, 30);
  for (int i = 0; i < 8000; ++i) {  // ground at 0, nothing on the roof area
    Point3D p;
    p.xyz = Eigen::Vector3d(u(rng), u(rng), 0);
    if (std::abs(p.xyz.x()) < 4 && std::abs(p.xyz.y()) < 4) continue;
    scene.points.push_back(p);
  }
  // An 8 x 8 m roof at 7 m matched at 16 points, 2 m apart (a point in
  // about one cell of three).
  for (double x = -3; x <= 3; x += 2)
    for (double y = -3; y <= 3; y += 2) {
      Point3D p;
      p.xyz = Eigen::Vector3d(x, y, 7);
      scene.points.push_back(p);
    }
  // Lone spikes on the ground.
  for (int i = 0; i < 10; ++i) {
    Point3D p;
    p.xyz = Eigen::Vector3d(-25 + 5 * i, 20, 6);
    scene.points.push_back(p);
  }
  DsmOptions opt;
  opt.cell_m = 1.25;
  opt.fill = DsmFill::kNearest;
  const HeightGrid g = BuildDsmFromPoints(opt, scene);
  auto up = [&](double x, double y) {
    const Eigen::Vector3d c = scene.site.UtmFromEnu(Eigen::Vector3d(x, y, 0));
    return g.HeightAt(c.x(), c.y()) - c.z();
  };
  EXPECT_NEAR(up(0, 0), 7, 0.3);
  EXPECT_NEAR(up(1, -1), 7, 0.3);
  EXPECT_NEAR(up(2, 2), 7, 0.3);
  for (double x = -3; x <= 3.01; x += 1) EXPECT_NEAR(up(x, 0), 7, 0.3) << x;
  for (int i = 0; i < 10; ++i) EXPECT_NEAR(up(-25 + 5 * i, 20), 0, 0.3) << i;
  opt.min_support = 0;
  const HeightGrid g0 = BuildDsmFromPoints(opt, scene);
  // Without the support rule the roof's outer cells are taken for spikes.
  for (double x : {-3.0, 3.0}) {
    const Eigen::Vector3d c = scene.site.UtmFromEnu(Eigen::Vector3d(x, 0, 0));
    EXPECT_LT(g0.HeightAt(c.x(), c.y()) - c.z(), 3.5) << x;
  }
}

TEST(Dsm, FarOffOutliersNeitherStretchNorPoisonTheGrid) {
  // 20 mistriangulated points 300 m away and 400 m deep (as SfM produced
  // on a real run): the grid stays on the data and no cell goes deep.
  Scene scene = SceneWithPoints(20000, 3, 0.0);
  for (int i = 0; i < 20; ++i) {
    Point3D p;
    p.xyz = Eigen::Vector3d(300 + 7 * i, -250 + 5 * i, -400);
    scene.points.push_back(p);
  }
  DsmOptions opt;
  opt.cell_m = 1.0;
  DsmSummary s;
  const HeightGrid g = BuildDsmFromPoints(opt, scene, &s);
  // Data span 60 m plus 2 x 5 m margin.
  EXPECT_LE(g.heights.cols, 72);
  EXPECT_LE(g.heights.rows, 72);
  double lo, hi;
  cv::minMaxLoc(g.heights, &lo, &hi);
  const double ground = scene.site.UtmFromEnu(Eigen::Vector3d(0, 0, 0)).z();
  EXPECT_GT(lo, ground - 5);
  EXPECT_LT(hi, ground + 15);
  // An isolated deep point inside the extent is rejected too.
  Scene one = SceneWithPoints(4000, 4, 0.0);
  Point3D deep;
  deep.xyz = Eigen::Vector3d(28, 28, -400);
  one.points.push_back(deep);
  const HeightGrid g2 = BuildDsmFromPoints(opt, one, &s);
  cv::minMaxLoc(g2.heights, &lo, &hi);
  EXPECT_GT(lo, ground - 5);
}

TEST(Dsm, TooFewPointsIsAnError) {
  EXPECT_THROW(BuildDsmFromPoints(DsmOptions(), SceneWithPoints(5, 2, 0)), Error);
}

// An external DSM in EPSG:4326 (another CRS) holding constant height h.
std::string WriteLonLatDsm(const testing::TempDir& dir, double lon0, double lat0, double span_deg,
                           double h) {
  cv::Mat f(100, 100, CV_32F, cv::Scalar(h));
  GeoTiffWriterOptions opt;
  opt.alpha = false;
  opt.tile_size = 64;
  const std::string path = dir.Join("dsm_ll.tif");
  WriteGeoTiff(path, f, {lon0, span_deg / 100, 0, lat0, 0, -span_deg / 100}, "EPSG:4326", opt);
  return path;
}

TEST(Dsm, ExternalDsmInAnotherCrsIsReprojected) {
  testing::TempDir dir;
  const SiteFrame site = testing::SyntheticSite();
  const std::string path = WriteLonLatDsm(dir, -97.7410, 30.2710, 0.002, 207.5);
  const Eigen::Vector3d c = site.UtmFromEnu(Eigen::Vector3d(0, 0, 0));
  DsmSummary s;
  const HeightGrid g =
      LoadDsm(path, site, c.head<2>().array() - 40, c.head<2>().array() + 40, 1.0, &s);
  EXPECT_NEAR(s.coverage, 1.0, 1e-9);
  EXPECT_NEAR(g.HeightAt(c.x(), c.y()), 207.5, 1e-3);
  // A mosaic on this DSM: ENU ground at 7.5 m; the synthetic frames see it.
  testing::SyntheticSceneOptions so;
  so.ground_up_m = 7.5;
  so.rows = 1;
  so.cols = 2;
  Scene scene = testing::MakeSyntheticScene(so);
  scene.ground_up_m = 0;  // wrong plane: the DSM must win
  OrthoOptions o;
  o.resolution_m = 0.2;
  o.tile_size = 128;
  o.surface = SurfaceKind::kDsm;
  o.dsm_path = path;
  o.write_dsm_path = dir.Join("used_dsm.tif");
  BuildOrthomosaic(o, scene, dir.Join("m.tif"));
  GeoRaster r = GeoRaster::Open(dir.Join("m.tif"));
  const cv::Mat m = r.ReadAll();
  double err = 0;
  int n = 0;
  for (int y = 0; y < m.rows; y += 3)
    for (int x = 0; x < m.cols; x += 3) {
      const cv::Vec4b p = m.at<cv::Vec4b>(y, x);
      if (p[3] == 0) continue;
      const Eigen::Vector2d en = r.info().GeoFromPixel(x + 0.5, y + 0.5);
      err += std::abs(p[1] - testing::TextureAt(en.x(), en.y(), 1));
      ++n;
    }
  ASSERT_GT(n, 1000);
  EXPECT_LT(err / n, 4.0);
  const RasterInfo d = ReadRasterInfo(dir.Join("used_dsm.tif"));
  EXPECT_EQ(d.epsg, 32614);
  EXPECT_EQ(d.cv_depth, CV_32F);
}

TEST(Dsm, DsmNotCoveringTheAreaIsAnError) {
  testing::TempDir dir;
  const SiteFrame site = testing::SyntheticSite();
  // 0.2 deg west of the site: no overlap.
  const std::string path = WriteLonLatDsm(dir, -97.95, 30.2710, 0.002, 200);
  const Eigen::Vector3d c = site.UtmFromEnu(Eigen::Vector3d(0, 0, 0));
  EXPECT_THROW(LoadDsm(path, site, c.head<2>().array() - 40, c.head<2>().array() + 40, 1.0), Error);
  // Partly covering: accepted, coverage reported.
  const std::string half = WriteLonLatDsm(dir, -97.7400, 30.2710, 0.002, 200);
  DsmSummary s;
  LoadDsm(half, site, c.head<2>().array() - 40, c.head<2>().array() + 40, 1.0, &s);
  EXPECT_GT(s.coverage, 0.2);
  EXPECT_LT(s.coverage, 0.8);
  // A DSM without CRS.
  cv::Mat f(10, 10, CV_32F, cv::Scalar(1));
  testing::WriteTextFile(dir.Join("x.txt"), "x");
  EXPECT_THROW(LoadDsm(dir.Join("x.txt"), site, c.head<2>(), c.head<2>(), 1.0), Error);
}

}  // namespace
}  // namespace evortho
