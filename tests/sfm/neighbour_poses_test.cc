#include "sfm/neighbour_poses.h"

#include <gtest/gtest.h>

#include "core/attitude.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// One strip of 6 images 1 s apart; the model (`work`) is the truth shifted
// 0.5 m east of the GNSS fixes, the caller's scene holds direct poses 3 m off.
struct Strip {
  testing::StageFixture f;
  Scene work, scene;
  std::vector<char> registered = {1, 1, 0, 1, 1, 1};
  std::vector<char> placed = std::vector<char>(6, 1);
  std::vector<char> trusted = std::vector<char>(6, 0);
};

Strip MakeStrip() {
  testing::SyntheticSurvey s;
  s.strips = 1;
  Strip st;
  st.f = testing::MakeStageFixture(s, 10, 0, 1);
  st.work = st.f.scene;
  for (auto& im : st.work.images) {
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world) + Eigen::Vector3d(0.5, 0, 0);
    im.cam_from_world = Rigid3d(im.cam_from_world.rotation, -(im.cam_from_world.rotation * c));
  }
  st.scene = st.f.scene;
  for (auto& im : st.scene.images) {
    const Eigen::Vector3d c = CenterInWorld(im.cam_from_world) + Eigen::Vector3d(0, 3, 0);
    im.cam_from_world = Rigid3d(im.cam_from_world.rotation, -(im.cam_from_world.rotation * c));
  }
  return st;
}

TEST(PoseFromNeighbours, AnUnregisteredImageMovesLikeItsNeighbour) {
  Strip st = MakeStrip();
  EXPECT_EQ(PoseFromNeighbours(5, true, st.work, st.registered, st.placed, st.trusted, &st.scene),
            1);
  const Image& im = st.scene.images[2];
  EXPECT_EQ(im.pose_source, PoseSource::kNeighbour);
  // Its GNSS position + the neighbour's 0.5 m offset, the neighbour's rotation.
  EXPECT_LT(
      (CenterInWorld(im.cam_from_world) - (im.prior.position_in_world + Eigen::Vector3d(0.5, 0, 0)))
          .norm(),
      1e-9);
  const int j =
      std::abs(st.work.images[1].t_s - im.t_s) <= std::abs(st.work.images[3].t_s - im.t_s) ? 1 : 3;
  EXPECT_LT(RotationAngleDeg(im.cam_from_world.rotation, st.work.images[j].cam_from_world.rotation),
            1e-9);
  // Registered images are not touched here.
  EXPECT_EQ(st.scene.images[1].pose_source, PoseSource::kDirect);
}

TEST(PoseFromNeighbours, AnOwnTrustedAttitudeIsKept) {
  Strip st = MakeStrip();
  const Eigen::Quaterniond own = st.scene.images[2].cam_from_world.rotation;
  st.scene.images[2].attitude = AttitudeFromWorldFromCam(own.conjugate().toRotationMatrix());
  st.trusted[2] = 1;
  ASSERT_EQ(PoseFromNeighbours(5, true, st.work, st.registered, st.placed, st.trusted, &st.scene),
            1);
  EXPECT_LT(RotationAngleDeg(st.scene.images[2].cam_from_world.rotation, own), 1e-9);
  // Given attitudes off: the neighbour's rotation.
  Strip off = MakeStrip();
  off.scene.images[2].attitude = st.scene.images[2].attitude;
  off.trusted[2] = 1;
  PoseFromNeighbours(5, false, off.work, off.registered, off.placed, off.trusted, &off.scene);
  EXPECT_GT(RotationAngleDeg(off.scene.images[2].cam_from_world.rotation, own), 0.01);
}

TEST(PoseFromNeighbours, NoGapNoNeighbour) {
  Strip st = MakeStrip();
  const Rigid3d before = st.scene.images[2].cam_from_world;
  EXPECT_EQ(PoseFromNeighbours(0, true, st.work, st.registered, st.placed, st.trusted, &st.scene),
            0);
  EXPECT_EQ(PoseFromNeighbours(0.5, true, st.work, st.registered, st.placed, st.trusted, &st.scene),
            0);
  EXPECT_EQ(st.scene.images[2].pose_source, PoseSource::kDirect);
  EXPECT_LT((CenterInWorld(st.scene.images[2].cam_from_world) - CenterInWorld(before)).norm(),
            1e-12);
}

}  // namespace
}  // namespace evortho
