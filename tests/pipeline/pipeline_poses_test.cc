// build --poses: the mosaic uses the given poses, and a ground height found
// from image motion is measured on the given poses, not on GNSS that may be
// metres off vertically (consumer receivers).
#include "pipeline/build.h"

#include <gtest/gtest.h>

#include "io/poses_csv.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(PipelinePoses, GroundFollowsTheGivenPosesNotBiasedGnss) {
  testing::SyntheticSurvey s;
  s.strips = 1;
  s.per_strip = 8;
  s.tilt_deg = 0;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);  // ground at up = 0
  testing::TempDir tmp("pipeline_poses");
  {
    Scene posed = scene;
    for (size_t i = 0; i < truth.size(); ++i) {
      posed.images[i].cam_from_world = truth[i];
      posed.images[i].pose_source = PoseSource::kGiven;
    }
    WritePosesCsv(posed, tmp.Join("poses.csv"));
  }
  // GNSS 6 m too high (and so the image-motion ground over it).
  for (auto& im : scene.images) im.prior.position_in_world.z() += 6.0;

  BuildOptions o;
  o.poses_path = tmp.Join("poses.csv");
  o.ortho.resolution_m = 0.2;
  o.work_dir = tmp.Join("work");
  o.write_report = false;
  Scene final_scene;
  const BuildSummary b = BuildMosaicFromScene(o, scene, tmp.Join("m.tif"), &final_scene);
  EXPECT_EQ(b.mode_used, "given poses");
  ASSERT_TRUE(final_scene.ground_up_m.has_value());
  EXPECT_NEAR(*final_scene.ground_up_m, 0.0, 0.5);  // was ~6 m before
  for (size_t i = 0; i < truth.size(); ++i)
    EXPECT_LT(
        (CenterInWorld(final_scene.images[i].cam_from_world) - CenterInWorld(truth[i])).norm(),
        1e-3);
}

}  // namespace
}  // namespace evortho
