#include "ortho/visibility.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "io/geotiff.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::SyntheticSite;
using testing::TextureAt;

// A UTM height grid of `cell_m` cells, `half_m` around `center` (UTM), with
// height ground_h + height_of(e - center.x, n - center.y).
HeightGrid GridAround(const Eigen::Vector3d& center, double half_m, double cell_m,
                      const std::function<double(double, double)>& height_of) {
  HeightGrid g;
  g.cell_m = cell_m;
  g.x0 = center.x() - half_m;
  g.y0 = center.y() + half_m;
  const int n = static_cast<int>(std::lround(2 * half_m / cell_m));
  g.heights.create(n, n, CV_64F);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      g.heights.at<double>(r, c) = center.z() + height_of(g.x0 + (c + 0.5) * cell_m - center.x(),
                                                          g.y0 - (r + 0.5) * cell_m - center.y());
  return g;
}

// Box building 10 x 10 m, 10 m tall on flat ground, camera 20 m west of it
// at 50 m: ground east of the box is hidden out to 17.5 m from the box's
// west wall (50 (x - 10) / (x + 20) < 10), everything else is seen.
TEST(Visibility, BoxHidesTheGroundBehindItFromASideCamera) {
  const SiteFrame site = SyntheticSite();
  const Eigen::Vector3d o = site.UtmFromEnu(Eigen::Vector3d::Zero());
  const HeightGrid grid = GridAround(o, 60, 0.25, [](double x, double y) {
    return (x > 0 && x < 10 && y > -5 && y < 5) ? 10.0 : 0.0;
  });
  VisibilityOptions vo;
  const DsmOcclusion occ(vo, grid, site);
  const Eigen::Vector3d cam = o + Eigen::Vector3d(-20, 0, 50);
  auto ground = [&](double x, double y, double h = 0) -> Eigen::Vector3d {
    return o + Eigen::Vector3d(x, y, h);
  };
  for (double x : {10.6, 12.0, 14.0, 16.5})
    EXPECT_TRUE(occ.OccludedUtm(ground(x, 0), cam)) << "behind the box, x = " << x;
  for (double x : {18.5, 21.0, 25.0, 40.0})
    EXPECT_FALSE(occ.OccludedUtm(ground(x, 0), cam)) << "past the shadow, x = " << x;
  for (double x : {-0.6, -5.0, -15.0, -30.0})
    EXPECT_FALSE(occ.OccludedUtm(ground(x, 0), cam)) << "in front, x = " << x;
  for (double x : {0.5, 5.0, 9.4})
    EXPECT_FALSE(occ.OccludedUtm(ground(x, 0, 10), cam)) << "on the roof, x = " << x;
  // Beside the box: the ray passes it at y = 8 (x + 20 ... ) > 5.
  EXPECT_FALSE(occ.OccludedUtm(ground(15, 8), cam));
  EXPECT_TRUE(occ.OccludedUtm(ground(15, 3), cam));
  // Directly below the camera nothing can hide a point.
  EXPECT_FALSE(occ.OccludedUtm(ground(-20, 0), cam));
  const VisibilityStats st = occ.stats();
  EXPECT_EQ(st.occluded, 5);
  EXPECT_EQ(st.rays, 18);
}

// The ENU -> UTM fit used for ENU queries agrees with the exact conversion.
TEST(Visibility, EnuQueriesMatchUtmQueries) {
  const SiteFrame site = SyntheticSite();
  const Eigen::Vector3d o = site.UtmFromEnu(Eigen::Vector3d::Zero());
  const HeightGrid grid = GridAround(o, 300, 1.0, [](double x, double y) {
    return (std::abs(x - 100) < 8 && std::abs(y + 50) < 8) ? 12.0 : 0.0;
  });
  const DsmOcclusion occ(VisibilityOptions(), grid, site);
  EXPECT_LT(occ.fit_residual_m(), 1e-3);
  for (const Eigen::Vector3d& enu :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(250, -280, 30), Eigen::Vector3d(-290, 270, 60)})
    EXPECT_LT((occ.UtmOfEnu(enu) - site.UtmFromEnu(enu)).norm(), 1e-3);
  // Same answers through ENU: building at ENU ~(100, -50), camera to its west.
  const Eigen::Vector3d cam(70, -50, 40);
  EXPECT_TRUE(occ.Occluded(site.EnuFromUtm(site.UtmFromEnu(Eigen::Vector3d(110, -50, 0))), cam));
  EXPECT_FALSE(occ.Occluded(Eigen::Vector3d(85, -50, 0), cam));
  EXPECT_FALSE(occ.Occluded(Eigen::Vector3d(100, -50, 12), cam));  // roof
}

// Block skipping answers as a plain march of every step does, on a DSM of
// random boxes (a few grazing rays may differ: the samples move after a jump).
TEST(Visibility, BlockSkippingAgreesWithAPlainMarch) {
  const SiteFrame site = SyntheticSite();
  const Eigen::Vector3d o = site.UtmFromEnu(Eigen::Vector3d::Zero());
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> pos(-70, 70), size(3, 12), height(3, 15);
  struct B {
    double x, y, w, d, h;
  };
  std::vector<B> boxes;
  for (int i = 0; i < 40; ++i)
    boxes.push_back({pos(rng), pos(rng), size(rng), size(rng), height(rng)});
  const HeightGrid grid = GridAround(o, 80, 0.2, [&](double x, double y) {
    double h = 0;
    for (const auto& b : boxes)
      if (std::abs(x - b.x) < b.w / 2 && std::abs(y - b.y) < b.d / 2) h = std::max(h, b.h);
    return h;
  });
  VisibilityOptions vo;
  const DsmOcclusion occ(vo, grid, site);
  const double step = std::max(vo.step_cells * grid.cell_m, vo.min_step_m);
  auto plain = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& c) {
    const Eigen::Vector3d d = c - p;
    const double len = d.head<2>().norm();
    for (double s = step; s < len; s += step) {
      const Eigen::Vector3d q = p + d * (s / len);
      const double h = grid.HeightAt(q.x(), q.y());
      if (h == h && h > q.z() + vo.clearance_m) return true;
    }
    return false;
  };
  int n = 0, occluded = 0, differ = 0;
  std::uniform_real_distribution<double> cam(-40, 40);
  for (int i = 0; i < 4000; ++i) {
    const Eigen::Vector3d c = o + Eigen::Vector3d(cam(rng), cam(rng), 40);
    const double x = pos(rng), y = pos(rng);
    const Eigen::Vector3d p(o.x() + x, o.y() + y, grid.HeightAt(o.x() + x, o.y() + y));
    const bool a = occ.OccludedUtm(p, c), b = plain(p, c);
    ++n;
    occluded += b;
    differ += a != b;
  }
  EXPECT_GT(occluded, 200);  // the boxes do hide a good share
  EXPECT_LE(differ, n / 200);
}

TEST(Visibility, OptionChecks) {
  std::string why;
  VisibilityOptions o;
  EXPECT_TRUE(o.Check(&why));
  o.step_cells = 0;
  EXPECT_FALSE(o.Check(&why));
  o = VisibilityOptions();
  o.clearance_m = -1;
  EXPECT_FALSE(o.Check(&why));
  o = VisibilityOptions();
  o.block_cells = 0;
  EXPECT_FALSE(o.Check(&why));
}

// --- Mosaics of a building: frames rendered by exact ray casting ---------

struct Box {
  Eigen::Vector3d lo, hi;  // ENU
};

// First hit of the ray c + t d (t > 0) with the box or the ground z = 0.
Eigen::Vector3d CastRay(const Eigen::Vector3d& c, const Eigen::Vector3d& d, const Box& b) {
  double t0 = 0, t1 = std::numeric_limits<double>::infinity();
  bool hit = true;
  for (int k = 0; k < 3 && hit; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      hit = c[k] >= b.lo[k] && c[k] <= b.hi[k];
      continue;
    }
    double a = (b.lo[k] - c[k]) / d[k], e = (b.hi[k] - c[k]) / d[k];
    if (a > e) std::swap(a, e);
    t0 = std::max(t0, a);
    t1 = std::min(t1, e);
    hit = t0 <= t1;
  }
  if (hit) return c + t0 * d;
  return c + (-c.z() / d.z()) * d;
}

Scene BoxScene(const Box& box) {
  testing::SyntheticSceneOptions so;
  so.rows = 2;
  so.cols = 3;
  Scene scene = testing::MakeSyntheticScene(so);
  const Camera& cam = scene.cameras.at(1);
  for (auto& im : scene.images) {
    const Rigid3d world_from_cam = im.cam_from_world.Inverse();
    const Eigen::Vector3d c = world_from_cam.translation;
    cv::Mat img(cam.height, cam.width, CV_8UC3);
    for (int v = 0; v < cam.height; ++v)
      for (int u = 0; u < cam.width; ++u) {
        const Eigen::Vector3d d = world_from_cam.rotation * cam.CamFromImg(Eigen::Vector2d(u, v));
        const Eigen::Vector3d utm = scene.site.UtmFromEnu(CastRay(c, d, box));
        for (int ch = 0; ch < 3; ++ch)
          img.at<cv::Vec3b>(v, u)[ch] = cv::saturate_cast<uchar>(TextureAt(utm.x(), utm.y(), ch));
      }
    im.pixels = img;
  }
  return scene;
}

HeightGrid BoxDsm(const SiteFrame& site, const Box& box) {
  const Eigen::Vector3d o = site.UtmFromEnu(Eigen::Vector3d::Zero());
  HeightGrid g = GridAround(o, 50, 0.2, [](double, double) { return 0.0; });
  for (int r = 0; r < g.heights.rows; ++r)
    for (int c = 0; c < g.heights.cols; ++c) {
      const Eigen::Vector3d enu = site.EnuFromUtm(
          Eigen::Vector3d(g.x0 + (c + 0.5) * g.cell_m, g.y0 - (r + 0.5) * g.cell_m, o.z()));
      if (enu.x() > box.lo.x() && enu.x() < box.hi.x() && enu.y() > box.lo.y() &&
          enu.y() < box.hi.y())
        g.heights.at<double>(r, c) = o.z() + box.hi.z();
    }
  return g;
}

struct RingError {
  double mean = 0;  // mean abs error vs the texture (levels)
  int64_t cells = 0;
  int64_t covered_total = 0;
};

// Error over the ground ring (0.3 .. 4 m) around the box.
RingError ErrorAroundBox(const std::string& path, const SiteFrame& site, const Box& box) {
  GeoRaster r = GeoRaster::Open(path);
  const cv::Mat m = r.ReadAll();
  RingError out;
  double sum = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const cv::Vec4b p = m.at<cv::Vec4b>(y, x);
      if (p[3] == 0) continue;
      ++out.covered_total;
      const Eigen::Vector2d en = r.info().GeoFromPixel(x + 0.5, y + 0.5);
      const Eigen::Vector3d enu = site.EnuFromUtm(Eigen::Vector3d(en.x(), en.y(), 200));
      const double dx = std::max({box.lo.x() - enu.x(), 0.0, enu.x() - box.hi.x()});
      const double dy = std::max({box.lo.y() - enu.y(), 0.0, enu.y() - box.hi.y()});
      const double d = std::hypot(dx, dy);
      if (d < 0.3 || d > 4) continue;
      for (int c = 0; c < 3; ++c) sum += std::abs(p[c] - TextureAt(en.x(), en.y(), c));
      ++out.cells;
    }
  out.mean = out.cells ? sum / (3.0 * out.cells) : 1e9;
  return out;
}

// An 8 x 6 m, 8 m tall building under the middle frames: without the
// occlusion test the most nadir frame paints its roof/wall onto the ground
// beside it; with the test the frames that see that ground are used.
TEST(Visibility, MosaicOfABuildingHasNoGhostsWithTheOcclusionTest) {
  testing::TempDir dir;
  const Box box{Eigen::Vector3d(-4, -3, 0), Eigen::Vector3d(4, 3, 8)};
  const Scene scene = BoxScene(box);
  const Surface surface = Surface::Dsm(BoxDsm(scene.site, box), 0.0);
  OrthoOptions o;
  o.resolution_m = 0.1;
  o.tile_size = 128;
  o.num_threads = 2;
  o.exposure.enabled = false;
  OrthoOptions off = o;
  off.visibility.enabled = false;
  const OrthoSummary s_on = BuildOrthomosaic(o, scene, surface, dir.Join("on.tif"));
  const OrthoSummary s_off = BuildOrthomosaic(off, scene, surface, dir.Join("off.tif"));
  EXPECT_GT(s_on.occluded_rays, 0);
  EXPECT_EQ(s_off.occlusion_rays, 0);
  const RingError on = ErrorAroundBox(dir.Join("on.tif"), scene.site, box);
  const RingError no = ErrorAroundBox(dir.Join("off.tif"), scene.site, box);
  ASSERT_GT(on.cells, 2000);
  // Every cell of the ring is seen by some frame (the 6 frames surround it).
  EXPECT_EQ(on.cells, no.cells);
  EXPECT_LT(on.mean, 4.0);
  EXPECT_GT(no.mean, 3 * on.mean);
  RecordProperty("ring_error_with", std::to_string(on.mean));
  RecordProperty("ring_error_without", std::to_string(no.mean));
  std::printf(
      "ground ring around the building: mean abs error %.2f levels with the occlusion "
      "test, %.2f without (%lld cells)\n",
      on.mean, no.mean, static_cast<long long>(on.cells));

  // Tile-border invariance with a DSM and the occlusion test (and graph-cut
  // seams, exposure and multiband blending on).
  OrthoOptions a = o, b = o;
  a.exposure.enabled = b.exposure.enabled = true;
  a.tile_size = 64;
  b.tile_size = 256;
  BuildOrthomosaic(a, scene, surface, dir.Join("a.tif"));
  BuildOrthomosaic(b, scene, surface, dir.Join("b.tif"));
  const cv::Mat ma = GeoRaster::Open(dir.Join("a.tif")).ReadAll();
  const cv::Mat mb = GeoRaster::Open(dir.Join("b.tif")).ReadAll();
  ASSERT_EQ(ma.size(), mb.size());
  EXPECT_LE(cv::norm(ma, mb, cv::NORM_INF), 1.0);
}

}  // namespace
}  // namespace evortho
