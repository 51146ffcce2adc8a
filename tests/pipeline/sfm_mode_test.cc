// build in SfM mode (issue 20): no separate direct-georeferencing pass. SfM
// poses the scene directly from its own verified matches (stage 3a) and the
// result is the one the separate ORB pass gave; a failed SfM still falls
// back to the full direct pass, and unregistered frames keep direct poses.
#include <cmath>

#include <gtest/gtest.h>

#include "pipeline/build.h"
#include "sfm/reconstruction.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

bool RanStage(const BuildSummary& b, const std::string& name) {
  for (const StageTiming& t : b.timings)
    if (t.stage == name) return true;
  return false;
}

double YawDeg(const Rigid3d& cam_from_world) {
  // Image top (-y of the camera) in the world, as a compass heading.
  const Eigen::Vector3d up = cam_from_world.rotation.conjugate() * Eigen::Vector3d(0, -1, 0);
  return std::atan2(up.x(), up.y()) * 180 / 3.14159265358979323846;
}

double AngleDeg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}

TEST(SfmMode, NoSeparateDirectPassAndTheSameResultAsWithIt) {
  testing::SyntheticSurvey s;
  s.strips = 2;
  s.per_strip = 7;
  std::vector<Rigid3d> truth;
  const Scene scene = testing::RenderSurvey(s, &truth);  // ground at up = 0
  testing::TempDir tmp("sfm_mode");

  // As the build ran before: the ORB direct pass, then SfM on its poses.
  Scene before = scene;
  const DirectGeorefSummary orb = DirectGeoreference(DirectGeorefOptions(), &before);
  ASSERT_EQ(orb.motion_source, ImageMotionSource::kOrb);
  SfmOptions so;
  so.work_dir = tmp.Join("before");
  const SfmSummary old_sfm = RunSfm(so, &before);
  ASSERT_TRUE(old_sfm.success) << old_sfm.message;

  BuildOptions o;
  o.ortho.resolution_m = 0.2;
  o.work_dir = tmp.Join("work");
  o.write_report = false;
  Scene after;
  const BuildSummary b = BuildMosaicFromScene(o, scene, tmp.Join("m.tif"), &after);
  ASSERT_EQ(b.mode_used, "sfm");
  EXPECT_TRUE(RanStage(b, "structure from motion"));
  EXPECT_FALSE(RanStage(b, "direct georeferencing"));
  EXPECT_FALSE(RanStage(b, "direct georeferencing (fallback)"));
  EXPECT_TRUE(b.direct_in_sfm);
  EXPECT_EQ(b.direct.motion_source, ImageMotionSource::kGivenPairs);
  EXPECT_EQ(b.direct.images_posed, static_cast<int>(scene.images.size()));
  // SfM's matches measure what ORB measured: the ground and most pairs.
  EXPECT_EQ(b.direct.ground_source, GroundSource::kImageMotion);
  EXPECT_NEAR(b.direct.ground_up_m, 0.0, 0.5);
  EXPECT_NEAR(b.direct.ground_up_m, orb.ground_up_m, 0.3);
  EXPECT_GE(b.direct.pairs_measured, 0.8 * orb.pairs_measured);

  EXPECT_EQ(b.sfm.num_registered, old_sfm.num_registered);
  EXPECT_EQ(b.sfm.num_registered, static_cast<int>(scene.images.size()));
  EXPECT_NEAR(b.sfm.rmse_px, old_sfm.rmse_px, 0.1 * old_sfm.rmse_px + 0.02);
  for (size_t i = 0; i < truth.size(); ++i) {
    const Eigen::Vector3d c = CenterInWorld(after.images[i].cam_from_world);
    EXPECT_LT((c - CenterInWorld(before.images[i].cam_from_world)).norm(), 0.02) << i;
    EXPECT_LT((c - CenterInWorld(truth[i])).norm(), 0.1) << i;
  }
  EXPECT_GT(b.ortho.num_frames_used, 0);
}

TEST(SfmMode, UnregisteredFramesKeepDirectPosesAndAFailedSfmFallsBackToTheDirectPass) {
  testing::SyntheticSurvey s;
  s.strips = 2;
  s.per_strip = 7;
  s.tilt_deg = 0;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  // Two frames drowned in blur and noise: SfM leaves them out.
  const std::vector<int> weak = {2, 3};
  for (int i : weak) testing::DegradeImage(12, 60, 100 + i, &scene.images[i].pixels);
  testing::TempDir tmp("sfm_mode_fallback");

  BuildOptions o;
  o.ortho.resolution_m = 0.25;
  o.write_report = false;
  o.sfm.neighbour_pose_max_gap_s = 0;  // keep direct poses
  o.work_dir = tmp.Join("work");
  Scene posed;
  const BuildSummary b = BuildMosaicFromScene(o, scene, tmp.Join("m.tif"), &posed);
  ASSERT_EQ(b.mode_used, "sfm");
  EXPECT_FALSE(RanStage(b, "direct georeferencing"));
  int kept_direct = 0;
  ASSERT_EQ(posed.images.size(), scene.images.size());
  for (size_t i = 0; i < posed.images.size(); ++i) {
    if (posed.images[i].pose_source != PoseSource::kDirect) continue;
    ++kept_direct;
    // GNSS = true centres; the heading from the strip's matches or track.
    EXPECT_LT((CenterInWorld(posed.images[i].cam_from_world) - CenterInWorld(truth[i])).norm(), 0.5)
        << i;
    EXPECT_LT(AngleDeg(YawDeg(posed.images[i].cam_from_world), YawDeg(truth[i])), 3.0) << i;
  }
  EXPECT_EQ(kept_direct, static_cast<int>(weak.size()));
  EXPECT_EQ(b.sfm.num_registered, static_cast<int>(scene.images.size() - weak.size()));

  // All images required: SfM fails, the full direct pass poses the scene.
  o.sfm.min_registered_fraction = 1.0;
  o.work_dir = tmp.Join("work_fail");
  const BuildSummary f = BuildMosaicFromScene(o, scene, tmp.Join("f.tif"), &posed);
  EXPECT_EQ(f.mode_used, "direct (SfM failed)");
  EXPECT_TRUE(RanStage(f, "direct georeferencing (fallback)"));
  EXPECT_FALSE(f.direct_in_sfm);
  EXPECT_EQ(f.direct.motion_source, ImageMotionSource::kOrb);
  for (const Image& im : posed.images) EXPECT_EQ(im.pose_source, PoseSource::kDirect);
  EXPECT_GT(f.ortho.num_frames_used, 0);
}

}  // namespace
}  // namespace evortho
