#include "sfm/level_components.h"

#include <cmath>

#include <gtest/gtest.h>

namespace evortho {
namespace {

// Images 0-4: the main block, level. Images 5-9: a transit leg of nadir
// cameras 2 m apart along a line 40 m above flat ground, rolled by roll_deg
// about that line (the freedom GNSS leaves it), with `num_points` ground
// points; across_m moves every other centre off the line.
struct Model {
  Scene work;
  TrackModel tracks;
  std::vector<char> registered = std::vector<char>(10, 1);
  std::vector<std::vector<int>> components = {{0, 1, 2, 3, 4}, {5, 6, 7, 8, 9}};
};

Model MakeModel(double roll_deg, int num_points, double across_m = 0) {
  Model m;
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 3, 0).normalized();
  const Eigen::Vector3d across = Eigen::Vector3d::UnitZ().cross(dir);
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = dir;
  world_from_cam.col(2) = -Eigen::Vector3d::UnitZ();
  world_from_cam.col(1) = world_from_cam.col(2).cross(world_from_cam.col(0));
  const Eigen::Quaterniond q_level(world_from_cam.transpose());
  const Eigen::Vector3d centre = 4.0 * dir + Eigen::Vector3d(0, 0, 40);
  const Eigen::Quaterniond r(Eigen::AngleAxisd(roll_deg * M_PI / 180, dir));
  for (int i = 0; i < 10; ++i) {
    Image im;
    im.name = "img_" + std::to_string(i);
    const int k = i % 5;
    Eigen::Vector3d c = 2.0 * k * dir + Eigen::Vector3d(0, 0, 40) + (k % 2 ? across_m : 0) * across;
    Eigen::Quaterniond q = q_level;
    if (i < 5) {
      c += Eigen::Vector3d(100, 0, 0);  // the main block, elsewhere
    } else {
      c = r * (c - centre) + centre;
      q = q_level * r.conjugate();
    }
    im.cam_from_world = Rigid3d(q, -(q * c));
    m.work.images.push_back(im);
  }
  for (int p = 0; p < num_points; ++p) {
    Eigen::Vector3d x = ((p * 37) % 50 - 25.0) * across + ((p * 13) % 40 - 12.0) * 0.25 * dir;
    x = r * (x - centre) + centre;
    m.tracks.tracks.push_back({{5 + p % 5, p}});
    m.tracks.states.push_back({true, x, {1}});
  }
  return m;
}

TEST(LevelComponents, ARolledLegIsLevelledAboutItsLine) {
  Model m = MakeModel(30, 200);
  const Rigid3d main_before = m.work.images[0].cam_from_world;
  RegistrationLog log;
  const LevelComponentsSummary s =
      LevelComponents(m.components, 1.0, &m.tracks, &m.work, &m.registered, &log);
  EXPECT_EQ(s.num_levelled, 1);
  EXPECT_EQ(s.num_dropped, 0);
  for (int i = 5; i < 10; ++i)
    EXPECT_LT(
        (OpticalAxisInWorld(m.work.images[i].cam_from_world) - Eigen::Vector3d(0, 0, -1)).norm(),
        1e-6);
  for (const TrackState& st : m.tracks.states) EXPECT_NEAR(st.xyz.z(), 0, 1e-6);
  EXPECT_EQ(m.registered, std::vector<char>(10, 1));
  EXPECT_TRUE(log.decided.empty());
  EXPECT_LT((CenterInWorld(m.work.images[0].cam_from_world) - CenterInWorld(main_before)).norm(),
            1e-12);
}

TEST(LevelComponents, ALegWithTooFewPointsIsDropped) {
  Model m = MakeModel(30, 10);
  RegistrationLog log;
  const LevelComponentsSummary s =
      LevelComponents(m.components, 1.0, &m.tracks, &m.work, &m.registered, &log);
  EXPECT_EQ(s.num_levelled, 0);
  EXPECT_EQ(s.num_dropped, 1);
  EXPECT_EQ(m.registered, (std::vector<char>{1, 1, 1, 1, 1, 0, 0, 0, 0, 0}));
  ASSERT_EQ(log.decided.size(), 5u);
  EXPECT_EQ(log.decided.at(7).first, UnregisteredReason::kComponentDropped);
  EXPECT_EQ(log.decided.at(7).second, "roll about its line free, too few points");
}

TEST(LevelComponents, ALegSpreadAcrossItsLineIsLeftToGnss) {
  Model m = MakeModel(30, 10, 3.0);  // too few points, but GNSS fixes the roll
  const Rigid3d before = m.work.images[6].cam_from_world;
  RegistrationLog log;
  const LevelComponentsSummary s =
      LevelComponents(m.components, 1.0, &m.tracks, &m.work, &m.registered, &log);
  EXPECT_EQ(s.num_levelled + s.num_dropped, 0);
  EXPECT_EQ(m.registered, std::vector<char>(10, 1));
  EXPECT_LT(RotationAngleDeg(m.work.images[6].cam_from_world.rotation, before.rotation), 1e-12);
}

TEST(LevelComponents, OneComponentIsLeftAlone) {
  Model m = MakeModel(30, 200);
  RegistrationLog log;
  const LevelComponentsSummary s = LevelComponents({{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}}, 1.0, &m.tracks,
                                                   &m.work, &m.registered, &log);
  EXPECT_EQ(s.num_levelled + s.num_dropped, 0);
}

}  // namespace
}  // namespace evortho
