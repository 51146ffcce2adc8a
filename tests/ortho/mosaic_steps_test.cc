// The named steps of BuildOrthomosaic on a small synthetic block (six nadir
// frames 30 m above a plane): frames, channels, resolution, output grid.
#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "ortho/ortho_internal.h"
#include "tests/ortho/synthetic_scene.h"

namespace evortho {
namespace {
using namespace ortho_internal;
using testing::MakeSyntheticScene;
using testing::SyntheticSceneOptions;

// Nadir GSD of the synthetic cameras: altitude / focal length.
double NadirGsd(const SyntheticSceneOptions& so) {
  const double f = 0.5 * so.width / std::tan(0.5 * so.hfov_deg * M_PI / 180);
  return so.altitude_m / f;
}

TEST(MosaicSteps, CollectFramesKeepsPosedFramesWithTheirGsdAndFootprint) {
  SyntheticSceneOptions so;
  Scene scene = MakeSyntheticScene(so);
  Image unposed = scene.images[0];
  unposed.name = "unposed.png";
  unposed.pose_source = PoseSource::kNone;
  scene.images.push_back(unposed);
  ASSERT_FALSE(scene.images.back().HasPose());
  OrthoOptions options;
  OrthoSummary summary;
  std::vector<double> gsds;
  const std::vector<FrameInfo> frames =
      CollectFrames(options, scene, Surface::Plane(so.ground_up_m), &summary, &gsds);
  ASSERT_EQ(frames.size(), 6u);
  EXPECT_EQ(summary.num_frames_skipped, 1);
  ASSERT_EQ(gsds.size(), 6u);
  for (double g : gsds) EXPECT_NEAR(g, NadirGsd(so), 1e-6);
  // Footprint width on the ground: 2 h tan(hfov / 2).
  const double width_m = 2 * so.altitude_m * std::tan(0.5 * so.hfov_deg * M_PI / 180);
  for (const FrameInfo& f : frames) {
    EXPECT_NEAR(f.utm_max.x() - f.utm_min.x(), width_m, 0.05 * width_m);
    EXPECT_EQ(f.channels_hint, 3);
  }
  EXPECT_EQ(MosaicChannels(scene, frames), 3);
}

TEST(MosaicSteps, GrayFramesMakeAGrayMosaic) {
  SyntheticSceneOptions so;
  so.gray = true;
  const Scene scene = MakeSyntheticScene(so);
  OrthoSummary summary;
  std::vector<double> gsds;
  const auto frames = CollectFrames(OrthoOptions(), scene, Surface::Plane(0.0), &summary, &gsds);
  EXPECT_EQ(MosaicChannels(scene, frames), 1);
}

TEST(MosaicSteps, NoFrameSeeingTheGroundIsAnError) {
  SyntheticSceneOptions so;
  const Scene scene = MakeSyntheticScene(so);
  OrthoSummary summary;
  std::vector<double> gsds;
  // The ground 100 m above the cameras: no frame sees it.
  EXPECT_THROW(CollectFrames(OrthoOptions(), scene, Surface::Plane(100.0), &summary, &gsds), Error);
}

TEST(MosaicSteps, ResolutionIsTheGivenOneOrTheMedianGsd) {
  OrthoOptions options;
  options.resolution_m = 0.05;
  OrthoSummary summary;
  EXPECT_DOUBLE_EQ(ChooseResolution(options, {0.2, 0.1, 0.3}, &summary), 0.05);
  EXPECT_DOUBLE_EQ(summary.median_gsd_m, 0.2);
  options.resolution_m = 0;  // auto
  OrthoSummary auto_summary;
  EXPECT_DOUBLE_EQ(ChooseResolution(options, {0.4, 0.1, 0.3, 0.2, 0.5}, &auto_summary), 0.3);
  OrthoSummary none;
  EXPECT_THROW(ChooseResolution(options, {}, &none), Error);
}

TEST(MosaicSteps, OutputGridCoversTheFootprintsSnappedToTheCell) {
  SyntheticSceneOptions so;
  const Scene scene = MakeSyntheticScene(so);
  OrthoOptions options;
  options.extent_margin_m = 2;
  OrthoSummary summary;
  std::vector<double> gsds;
  std::vector<FrameInfo> frames =
      CollectFrames(options, scene, Surface::Plane(0.0), &summary, &gsds);
  Eigen::Vector2d lo = frames[0].utm_min, hi = frames[0].utm_max;
  for (const auto& f : frames) {
    lo = lo.cwiseMin(f.utm_min);
    hi = hi.cwiseMax(f.utm_max);
  }
  const double res = 0.25;
  const OrthoGrid grid = MakeOutputGrid(options, scene, 0.0, res, &frames);
  // Corner on the cell lattice, within one cell outside the margin.
  EXPECT_NEAR(std::remainder(grid.x0, res), 0, 1e-6);
  EXPECT_NEAR(std::remainder(grid.y0, res), 0, 1e-6);
  EXPECT_LE(grid.x0, lo.x() - 2);
  EXPECT_GT(grid.x0, lo.x() - 2 - res);
  EXPECT_GE(grid.y0, hi.y() + 2);
  EXPECT_LT(grid.y0, hi.y() + 2 + res);
  EXPECT_GE(grid.x0 + grid.width * res, hi.x() + 2);
  EXPECT_LT(grid.x0 + grid.width * res, hi.x() + 2 + res);
  EXPECT_LE(grid.y0 - grid.height * res, lo.y() - 2);
  EXPECT_DOUBLE_EQ(grid.h_ref, scene.site.origin().alt_m);
  // Each frame's pixel bounds hold its footprint, one pixel of slack.
  for (const FrameInfo& f : frames) {
    const Eigen::Vector2d a = grid.PixelOfUtm(f.utm_min.x(), f.utm_max.y());
    const Eigen::Vector2d b = grid.PixelOfUtm(f.utm_max.x(), f.utm_min.y());
    EXPECT_LE(f.px_min.x(), a.x() - 1);
    EXPECT_LE(f.px_min.y(), a.y() - 1);
    EXPECT_GE(f.px_max.x(), b.x() + 1);
    EXPECT_GE(f.px_max.y(), b.y() + 1);
    EXPECT_GE(f.px_min.x(), -2);
    EXPECT_LE(f.px_max.x(), grid.width + 1);
  }
}

}  // namespace
}  // namespace evortho
