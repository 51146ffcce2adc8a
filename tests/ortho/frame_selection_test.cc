// Frames for the mosaic: below --min-agl or (direct poses) climbing are left
// out; after SfM the heights are over the ground plane of the points.
#include "ortho/frame_selection.h"

#include <gtest/gtest.h>

#include "core/error.h"

namespace evortho {
namespace {

// Posed nadir-ish images at the given centres (identity rotation is enough:
// only the centres matter here).
Scene SceneAt(const std::vector<Eigen::Vector3d>& centres) {
  Scene scene;
  for (size_t i = 0; i < centres.size(); ++i) {
    Image im;
    im.image_id = static_cast<int>(i) + 1;
    im.name = "f" + std::to_string(i);
    im.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -centres[i]);
    im.pose_source = PoseSource::kDirect;
    scene.images.push_back(im);
  }
  return scene;
}

DirectGeorefSummary DirectFrames(const std::vector<double>& agl,
                                 const std::vector<bool>& vertical) {
  DirectGeorefSummary d;
  for (size_t i = 0; i < agl.size(); ++i) {
    DirectFrame f;
    f.agl_m = agl[i];
    f.vertical_motion = vertical[i];
    d.frames.push_back(f);
  }
  return d;
}

TEST(FrameSelection, DirectLeavesOutLowAndClimbingFrames) {
  Scene scene = SceneAt(std::vector<Eigen::Vector3d>(6, Eigen::Vector3d::Zero()));
  scene.images[5].pose_source = PoseSource::kNone;  // not offered
  const DirectGeorefSummary d =
      DirectFrames({5, 19.9, 26, 35, 35, 2}, {true, false, true, false, false, false});
  FrameSelectionOptions o;
  FrameSelectionSummary s = SelectFramesDirect(o, scene, d);
  EXPECT_TRUE(s.applied);
  EXPECT_EQ(s.frames_posed, 5);
  EXPECT_EQ(s.below_min_agl, 2);    // 5 m (also climbing: counted once) and 19.9 m
  EXPECT_EQ(s.vertical_motion, 1);  // 26 m climbing
  EXPECT_EQ(s.left_out, (std::vector<int>{0, 1, 2}));
  EXPECT_NE(s.BriefReport().find("2 of 5 posed frames"), std::string::npos) << s.BriefReport();

  o.skip_vertical_motion = false;
  EXPECT_EQ(SelectFramesDirect(o, scene, d).left_out, (std::vector<int>{0, 1}));
  o.min_agl_m = 0;
  EXPECT_TRUE(SelectFramesDirect(o, scene, d).left_out.empty());
}

TEST(FrameSelection, EverythingTooLowIsAnErrorNamingTheOption) {
  const Scene scene = SceneAt(std::vector<Eigen::Vector3d>(3, Eigen::Vector3d::Zero()));
  FrameSelectionOptions o;
  try {
    SelectFramesDirect(o, scene, DirectFrames({12, 14, 15}, {false, false, false}));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "--min-agl");
    EXPECT_NE(std::string(e.what()).find("lower --min-agl"), std::string::npos) << e.what();
  }
  o.min_agl_m = -1;
  std::string why;
  EXPECT_FALSE(o.Check(&why));
}

TEST(FrameSelection, SfmHeightsAreOverTheGroundPlaneOfThePoints) {
  // Ground z = 5 + 0.1 x (tilted 5.7 deg); cameras at 30 m above it except
  // two low ones at x = 0 and x = 40.
  Scene scene = SceneAt({{0, 0, 5 + 12}, {10, 0, 6 + 30}, {20, 0, 7 + 30}, {40, 0, 9 + 18}});
  for (int x = -10; x <= 50; x += 2)
    for (int y = -10; y <= 10; y += 2) {
      Point3D p;
      p.xyz = Eigen::Vector3d(x, y, 5 + 0.1 * x);
      scene.points.push_back(p);
    }
  // The SfM poses are not checked for vertical motion.
  const FrameSelectionSummary s =
      SelectFramesOverPoints(FrameSelectionOptions(), scene, PlaneFitOptions());
  EXPECT_EQ(s.ground, SelectionGround::kSfmPlane);
  EXPECT_EQ(s.left_out, (std::vector<int>{0, 3}));
  EXPECT_EQ(s.below_min_agl, 2);
  EXPECT_NEAR(s.median_agl_m, 30.0, 1e-6);
}

}  // namespace
}  // namespace evortho
