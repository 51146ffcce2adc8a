// Resolution-aware view selection (ortho/view_gsd.h): the local GSD from the
// projection Jacobian, the sharper view winning a cell, and the GSD cap.
#include "ortho/view_gsd.h"

#include <cmath>
#include <string>

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "io/geotiff.h"
#include "ortho/ortho_internal.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::MakeSyntheticScene;
using testing::RenderGround;
using testing::SyntheticSceneOptions;

constexpr double kPi = 3.14159265358979323846;

// Moves image `k` of `scene` to a camera at ENU `center` with `attitude` and
// renders its pixels again from the true texture (ground z = 0).
void MoveFrame(Scene* scene, int k, const Eigen::Vector3d& center, const Attitude& attitude) {
  Image& im = scene->images[k];
  const Eigen::Matrix3d cam_from_world = WorldFromCamRotation(attitude).transpose();
  im.cam_from_world = Rigid3d(Eigen::Quaterniond(cam_from_world), -(cam_from_world * center));
  im.pixels = RenderGround(scene->site, scene->cameras.at(im.camera_id), im.cam_from_world, false,
                           1.0, [](double, double) { return 0.0; });
}

ortho_internal::FrameInfo InfoOf(const Scene& scene, int k) {
  ortho_internal::FrameInfo f;
  const Image& im = scene.images[k];
  f.camera = &scene.cameras.at(im.camera_id);
  f.R = im.cam_from_world.rotation.toRotationMatrix();
  f.t = im.cam_from_world.translation;
  f.center = im.cam_from_world.Inverse().translation;
  return f;
}

TEST(ViewGsd, LocalGsdMatchesTheFlatGroundFormula) {
  // Nadir: H / f everywhere. Tilted by theta: H / (f cos^2 theta) at the
  // image centre (stretched along the tilt), H / (f cos theta) across.
  SyntheticSceneOptions so;
  so.rows = so.cols = 1;
  Scene scene = MakeSyntheticScene(so);
  const double f_px = scene.cameras.at(1).fx, H = so.altitude_m;
  const ortho_internal::FrameInfo nadir = InfoOf(scene, 0);
  EXPECT_NEAR(ortho_internal::FrameCentreGsd(nadir, 0), H / f_px, 1e-9);
  // A ground point 10 m off the nadir point: same GSD for a nadir pinhole.
  const Eigen::Vector3d off = nadir.R * Eigen::Vector3d(10, 5, 0) + nadir.t;
  EXPECT_NEAR(ortho_internal::LocalGsd(nadir, off), H / f_px, 1e-9);
  const double theta = 35 * kPi / 180;
  MoveFrame(&scene, 0, Eigen::Vector3d(0, 0, H), Attitude{0, -90 + 35, 0});
  const ortho_internal::FrameInfo tilted = InfoOf(scene, 0);
  EXPECT_NEAR(ortho_internal::FrameCentreGsd(tilted, 0),
              H / (f_px * std::cos(theta) * std::cos(theta)), 1e-6);
}

TEST(ViewGsd, TheSharperViewTakesTheCell) {
  // Frame 1 at 30 m, frame 2 at 90 m (3x coarser) 4 m east. Near frame 2's
  // nadir point the old score (most nadir ray) picks frame 2; with the GSD
  // in the score frame 1 wins wherever it sees the ground.
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  so.cols = 2;
  Scene scene = MakeSyntheticScene(so);
  MoveFrame(&scene, 0, Eigen::Vector3d(0, 0, 30), Attitude{0, -90, 0});
  MoveFrame(&scene, 1, Eigen::Vector3d(4, 0, 90), Attitude{0, -90, 0});
  OrthoOptions o;
  o.resolution_m = 0.2;
  o.tile_size = 128;
  o.num_threads = 2;
  o.view_gsd.max_gsd_ratio = 0;  // selection only
  o.seams.mode = SeamMode::kScore;
  auto label_share_at_frame2_nadir = [&](double weight, const std::string& name) {
    OrthoOptions oo = o;
    oo.view_gsd.gsd_weight = weight;
    oo.labels_path = dir.Join(name + ".labels.tif");
    const OrthoSummary s = BuildOrthomosaic(oo, scene, dir.Join(name + ".tif"));
    GeoRaster lr = GeoRaster::Open(oo.labels_path);
    const cv::Mat l = lr.ReadAll();
    // Cells within 3 m of frame 2's nadir point (inside frame 1's footprint).
    const Eigen::Vector2d nadir2 = scene.site.UtmFromEnu(Eigen::Vector3d(4, 0, 0)).head<2>();
    int n = 0, from1 = 0;
    for (int y = 0; y < l.rows; ++y)
      for (int x = 0; x < l.cols; ++x) {
        const Eigen::Vector2d en = lr.info().GeoFromPixel(x + 0.5, y + 0.5);
        if ((en - nadir2).norm() > 3) continue;
        ++n;
        from1 += l.at<uint16_t>(y, x) == 1;
      }
    EXPECT_GT(n, 500);
    EXPECT_GT(s.view_gsd.reference_gsd_m, 0);
    return n ? static_cast<double>(from1) / n : 0.0;
  };
  EXPECT_LT(label_share_at_frame2_nadir(0, "nadir_only"), 0.05);  // the old choice
  EXPECT_GT(label_share_at_frame2_nadir(1, "gsd"), 0.99);
}

TEST(ViewGsd, CellsOnlyACoarseViewSeesStayTransparentAndAreReported) {
  // Three frames at 30 m (GSD g) in a row and one at 120 m (4 g) above the
  // middle: the reference is g (median of the frames' centre GSD), the cap
  // 2.5 g removes the high frame, so only the union of the low footprints is
  // covered and the rest of the high one is reported as removed.
  testing::TempDir dir;
  SyntheticSceneOptions so;
  so.rows = 1;
  so.cols = 4;
  Scene scene = MakeSyntheticScene(so);
  for (int k = 0; k < 3; ++k)
    MoveFrame(&scene, k, Eigen::Vector3d((k - 1) * 18.0, 0, 30), Attitude{0, -90, 0});
  MoveFrame(&scene, 3, Eigen::Vector3d(0, 0, 120), Attitude{0, -90, 0});
  const double half_w = 30 * std::tan(35 * kPi / 180), half_h = half_w * 240 / 320;
  const double low_union_m2 = (2 * half_w + 36) * 2 * half_h;
  const double high_m2 = (2 * 4 * half_w) * (2 * 4 * half_h);
  OrthoOptions o;
  o.resolution_m = 0.25;
  o.tile_size = 128;
  o.num_threads = 2;
  o.labels_path = dir.Join("capped.labels.tif");
  const OrthoSummary s = BuildOrthomosaic(o, scene, dir.Join("capped.tif"));
  const ViewGsdSummary& v = s.view_gsd;
  const double g = 30 / scene.cameras.at(1).fx;
  EXPECT_NEAR(v.reference_gsd_m, g, 1e-6 * g);
  EXPECT_NEAR(v.cap_gsd_m, 2.5 * g, 1e-6 * g);
  const double covered_m2 = s.covered_pixels * 0.25 * 0.25;
  EXPECT_NEAR(covered_m2, low_union_m2, 0.03 * low_union_m2);
  EXPECT_NEAR(v.seen_area_m2, high_m2, 0.03 * high_m2);
  EXPECT_NEAR(v.removed_area_m2, high_m2 - low_union_m2, 0.03 * high_m2);
  EXPECT_NEAR(v.removed_percent, 100 * v.removed_area_m2 / v.seen_area_m2, 1e-9);
  EXPECT_EQ(v.coarse_source_pixels, 0);  // nothing above 2x the median is left
  // The output is cropped to the low frames; the high frame is never a source.
  EXPECT_LT(s.width * 0.25, 2 * half_w + 36 + 2);
  const cv::Mat l = GeoRaster::Open(o.labels_path).ReadAll();
  EXPECT_EQ(cv::countNonZero(l == 4), 0);

  // No cap: every cell the high frame sees is covered, most of it from the
  // high frame, and the report's coarse share says so (score seams: the
  // graph cut may hand a corridor of the low frames' cells to the high one).
  o.view_gsd.max_gsd_ratio = 0;
  o.seams.mode = SeamMode::kScore;
  const OrthoSummary u = BuildOrthomosaic(o, scene, dir.Join("uncapped.tif"));
  EXPECT_NEAR(u.covered_pixels * 0.25 * 0.25, high_m2, 0.03 * high_m2);
  EXPECT_DOUBLE_EQ(u.view_gsd.removed_area_m2, 0);
  const double expected_share = 100 * (high_m2 - low_union_m2) / high_m2;
  EXPECT_NEAR(u.view_gsd.coarse_source_percent, expected_share, 1.5);
}

TEST(ViewGsd, OptionsAreChecked) {
  ViewGsdOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.max_gsd_ratio = 0.5;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("max_gsd_ratio"), std::string::npos);
  o.max_gsd_ratio = 0;
  EXPECT_TRUE(o.Check(&why));
  o.gsd_weight = -1;
  EXPECT_FALSE(o.Check(&why));
  o.gsd_weight = std::nan("");
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace evortho
