#include "sfm/leveling.h"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Dense>

namespace evortho {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// 5x5 cameras 20 m apart, nadir, 50 m above a ground of 400 points.
// `world_from_true` maps the true layout into the reconstruction's frame
// (a gauge error); `ground_slope_deg` tilts the true ground about the x axis;
// cameras follow the ground (constant AGL) when `terrain_following`.
Scene MakeScene(double gauge_tilt_deg, double ground_slope_deg, bool terrain_following,
                double sigma_m) {
  Scene scene;
  Camera cam = PinholeFromFov(800, 600, 70);
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  const Eigen::Matrix3d gauge =
      Eigen::AngleAxisd(gauge_tilt_deg * kDeg, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const double slope = std::tan(ground_slope_deg * kDeg);
  int id = 1;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      const double x = 20.0 * i, y = 20.0 * j;
      const double z = 50.0 + (terrain_following ? slope * y : 0.0);
      Image im;
      im.image_id = id++;
      im.camera_id = 1;
      im.prior.valid = true;
      im.prior.sigma_m = Eigen::Vector3d::Constant(sigma_m);
      const Eigen::Vector3d centre = gauge * Eigen::Vector3d(x, y, z);
      im.prior.position_in_world = centre;
      const Eigen::Matrix3d world_from_cam = gauge * WorldFromCamRotation(Attitude{0, -90, 0});
      im.cam_from_world = Rigid3d(Eigen::Quaterniond(world_from_cam), centre).Inverse();
      im.pose_source = PoseSource::kSfm;
      scene.images.push_back(im);
    }
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < 20; ++j) {
      Point3D p;
      const double x = -10 + 6.0 * i, y = -10 + 6.0 * j;
      p.xyz = gauge * Eigen::Vector3d(x, y, slope * y + 0.1 * std::sin(i * 1.7 + j));
      scene.points.push_back(p);
    }
  scene.ground_up_m = 0.0;
  return scene;
}

double GroundTiltDeg(const Scene& scene) {
  // Normal of the least-squares plane through the points.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : scene.points) mean += p.xyz;
  mean /= scene.points.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : scene.points) cov += (p.xyz - mean) * (p.xyz - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  return std::acos(std::abs(es.eigenvectors().col(0).z())) / kDeg;
}

TEST(Leveling, ConsumerGnssGaugeTiltIsRemoved) {
  Scene scene = MakeScene(12.0, 0.0, false, 10.0);
  EXPECT_NEAR(GroundTiltDeg(scene), 12.0, 0.1);
  const LevelingSummary s = LevelToGround(LevelingOptions(), &scene);
  EXPECT_TRUE(s.applied) << s.reason;
  EXPECT_NEAR(s.tilt_before_deg, 12.0, 0.2);
  EXPECT_LT(GroundTiltDeg(scene), 0.2);
  // Cameras are nadir again and the layout keeps its size.
  for (const auto& im : scene.images) {
    const Eigen::Vector3d axis = im.cam_from_world.rotation.conjugate() * Eigen::Vector3d::UnitZ();
    EXPECT_LT(std::acos(-axis.z()) / kDeg, 0.3);
  }
  EXPECT_NEAR((CenterInWorld(scene.images[0].cam_from_world) -
               CenterInWorld(scene.images[24].cam_from_world))
                  .norm(),
              std::hypot(80.0, 80.0), 1e-6);
}

TEST(Leveling, RtkOnARealSlopeIsKept) {
  Scene scene = MakeScene(0.0, 15.0, false, 0.02);
  const LevelingSummary s = LevelToGround(LevelingOptions(), &scene);
  EXPECT_FALSE(s.applied) << s.reason;
  EXPECT_NEAR(GroundTiltDeg(scene), 15.0, 0.2);
}

TEST(Leveling, RtkTerrainFollowingSlopeIsKept) {
  // Cameras parallel to the ground, but RTK altitude: a real slope.
  Scene scene = MakeScene(0.0, 15.0, true, 0.02);
  const LevelingSummary s = LevelToGround(LevelingOptions(), &scene);
  EXPECT_FALSE(s.applied) << s.reason;
}

TEST(Leveling, DriftingAltitudeTiltIsRemovedEvenWhenLarge) {
  // Consumer altitude drift tilts cameras and ground together by 40 deg; the
  // vertical sigma alone (3 x atan(18 / 98) = 31 deg) would call it resolved.
  Scene scene = MakeScene(40.0, 0.0, false, 2.0);
  LevelingOptions o;
  o.gnss_sigma_m = 2.0;
  o.gnss_sigma_v_m = 18.0;
  const LevelingSummary s = LevelToGround(o, &scene);
  EXPECT_TRUE(s.applied) << s.reason;
  EXPECT_LT(s.camera_plane_angle_deg, 1.0);
  EXPECT_LT(GroundTiltDeg(scene), 0.2);
}

TEST(Leveling, DriftTiltOfANadirBlockBeyond45DegIsRemoved) {
  // examples/caliterra: 25 m of altitude drift between two strips 18 m
  // apart tilted the block 57 deg; it was left tilted (above the 45 deg cap)
  // and its mosaic hinged on a ground plane through 89 of 11,641 points.
  Scene scene = MakeScene(57.0, 0.0, false, 2.0);
  LevelingOptions o;
  o.gnss_sigma_m = 2.0;
  o.gnss_sigma_v_m = 18.0;
  const LevelingSummary s = LevelToGround(o, &scene);
  EXPECT_TRUE(s.applied) << s.reason;
  EXPECT_LT(s.axis_to_normal_deg, 1.0);
  EXPECT_GT(s.plane_support, 0.9);
  EXPECT_LT(GroundTiltDeg(scene), 0.2);
}

TEST(Leveling, LargeTiltIsKeptWhenTheCamerasDoNotLookAlongTheGround) {
  Scene scene = MakeScene(57.0, 0.0, false, 2.0);
  // Optical axes 40 deg off the ground normal: not a nadir block tilted as
  // a whole, so beyond 45 deg something else is wrong.
  const Eigen::Vector3d across =
      Eigen::AngleAxisd(57 * kDeg, Eigen::Vector3d::UnitX()) * Eigen::Vector3d::UnitY();
  const Eigen::Quaterniond turn(Eigen::AngleAxisd(40 * kDeg, across));
  for (auto& im : scene.images) {
    Rigid3d world_from_cam = im.cam_from_world.Inverse();
    world_from_cam.rotation = (turn * world_from_cam.rotation).normalized();
    im.cam_from_world = world_from_cam.Inverse();
  }
  LevelingOptions o;
  o.gnss_sigma_m = 2.0;
  o.gnss_sigma_v_m = 18.0;
  const LevelingSummary s = LevelToGround(o, &scene);
  EXPECT_FALSE(s.applied);
  EXPECT_NEAR(s.axis_to_normal_deg, 40.0, 1.0);
  EXPECT_NEAR(GroundTiltDeg(scene), 57.0, 0.2);
}

TEST(Leveling, LevelGroundIsLeftAlone) {
  Scene scene = MakeScene(0.0, 0.0, false, 10.0);
  const Rigid3d before = scene.images[3].cam_from_world;
  const LevelingSummary s = LevelToGround(LevelingOptions(), &scene);
  EXPECT_FALSE(s.applied);
  EXPECT_LT((scene.images[3].cam_from_world.translation - before.translation).norm(), 1e-12);
}

}  // namespace
}  // namespace evortho

namespace evortho {
namespace {

// A transit leg: 5 nadir cameras 2 m apart along the line y = 3 x (40 m up),
// above flat ground at z = 0, then the whole leg rolled by `roll_deg` about
// that line (the freedom GNSS leaves it).
struct Leg {
  std::vector<Rigid3d> poses;
  std::vector<Eigen::Vector3d> points;
  std::vector<Rigid3d> true_poses;
};

Leg MakeLeg(double roll_deg, double across_m = 0) {
  Leg leg;
  const Eigen::Vector3d dir = Eigen::Vector3d(1, 3, 0).normalized();
  const Eigen::Vector3d across = Eigen::Vector3d(0, 0, 1).cross(dir);
  // Nadir camera with x along the line: camera z = down, y = x cross z.
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = dir;
  world_from_cam.col(2) = -Eigen::Vector3d::UnitZ();
  world_from_cam.col(1) = world_from_cam.col(2).cross(world_from_cam.col(0));
  const Eigen::Quaterniond q_cw(world_from_cam.transpose());
  for (int i = 0; i < 5; ++i) {
    const Eigen::Vector3d c =
        2.0 * i * dir + Eigen::Vector3d(0, 0, 40) + (i % 2 ? across_m : 0) * across;
    leg.true_poses.push_back(Rigid3d(q_cw, -(q_cw * c)));
  }
  for (int k = 0; k < 200; ++k)
    leg.points.push_back(((k * 37) % 50 - 25.0) * across + ((k * 13) % 40 - 12.0) * 0.25 * dir);
  const Eigen::Vector3d centre = 4.0 * dir + Eigen::Vector3d(0, 0, 40);
  const Eigen::Quaterniond r(Eigen::AngleAxisd(roll_deg * kDeg, dir));
  for (const Rigid3d& p : leg.true_poses) {
    const Eigen::Vector3d c = r * (CenterInWorld(p) - centre) + centre;
    const Eigen::Quaterniond q = p.rotation * r.conjugate();
    leg.poses.push_back(Rigid3d(q, -(q * c)));
  }
  for (auto& x : leg.points) x = r * (x - centre) + centre;
  return leg;
}

ComponentLevelingSummary Level(Leg* leg, double resolvable_m) {
  std::vector<Rigid3d*> poses;
  std::vector<Eigen::Vector3d*> points;
  for (auto& p : leg->poses) poses.push_back(&p);
  for (auto& x : leg->points) points.push_back(&x);
  return LevelComponentAboutAxis(poses, points, resolvable_m);
}

TEST(ComponentLeveling, RollOfATransitLegAboutItsLineIsUndone) {
  for (double roll : {-150.0, -30.0, 5.0, 85.0, 170.0}) {
    Leg leg = MakeLeg(roll);
    const ComponentLevelingSummary s = Level(&leg, 1.0);
    ASSERT_TRUE(s.applied) << roll << ": " << s.reason;
    EXPECT_EQ(s.outcome, ComponentLevelingOutcome::kLevelled);
    EXPECT_NEAR(std::abs(s.rotation_deg), std::abs(roll), 1e-6);  // sign: axis orientation
    for (size_t i = 0; i < leg.poses.size(); ++i) {
      EXPECT_LT(RotationAngleDeg(leg.poses[i].rotation, leg.true_poses[i].rotation), 1e-6) << roll;
      EXPECT_LT((CenterInWorld(leg.poses[i]) - CenterInWorld(leg.true_poses[i])).norm(), 1e-6);
    }
    for (const auto& x : leg.points) EXPECT_NEAR(x.z(), 0, 1e-6);
  }
}

TEST(ComponentLeveling, LegSpreadAcrossItsLineIsLeftToGnss) {
  // Centres 3 m either side of the line: GNSS resolves the roll.
  Leg leg = MakeLeg(20, 3.0);
  const std::vector<Rigid3d> before = leg.poses;
  const ComponentLevelingSummary s = Level(&leg, 1.0);
  EXPECT_FALSE(s.applied);
  EXPECT_EQ(s.outcome, ComponentLevelingOutcome::kGnssFixesRoll);
  EXPECT_GT(s.across_spread_m, 1.0);
  EXPECT_LT(RotationAngleDeg(leg.poses[0].rotation, before[0].rotation), 1e-12);
  Leg few = MakeLeg(20);
  few.points.resize(10);
  const ComponentLevelingSummary f = Level(&few, 1.0);
  EXPECT_FALSE(f.applied);
  EXPECT_EQ(f.outcome, ComponentLevelingOutcome::kTooFewPoints);
}

}  // namespace
}  // namespace evortho
