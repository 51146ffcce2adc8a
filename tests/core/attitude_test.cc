#include "core/attitude.h"

#include <cmath>

#include <gtest/gtest.h>

namespace evortho {
namespace {

constexpr double kRad = M_PI / 180;

// DJI's gimbal angles written out independently of core/attitude.cc: the
// gimbal frame (x forward along the optical axis at pitch 0, y right, z
// down) in NED is Rz(yaw) Ry(pitch) Rx(roll), intrinsic z-y-x (DJI Mobile
// SDK "Gimbal" and "Flight controller" concepts: yaw clockwise from north,
// pitch positive up, roll positive right side down); the camera frame
// (x right, y down, z optical axis) is x_cam = y_gimbal, y_cam = z_gimbal,
// z_cam = x_gimbal; ENU from NED swaps north and east and flips down.
Eigen::Matrix3d EnuFromCamByDjiZyx(double yaw_deg, double pitch_deg, double roll_deg) {
  const Eigen::Matrix3d ned_from_gimbal =
      (Eigen::AngleAxisd(yaw_deg * kRad, Eigen::Vector3d::UnitZ()) *
       Eigen::AngleAxisd(pitch_deg * kRad, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(roll_deg * kRad, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();
  Eigen::Matrix3d gimbal_from_cam;
  gimbal_from_cam << 0, 0, 1,  //
      1, 0, 0,                 //
      0, 1, 0;
  Eigen::Matrix3d enu_from_ned;
  enu_from_ned << 0, 1, 0,  //
      1, 0, 0,              //
      0, 0, -1;
  return enu_from_ned * ned_from_gimbal * gimbal_from_cam;
}

// Horizontal heading (deg clockwise from north) of a world (ENU) direction.
double HeadingDeg(const Eigen::Vector3d& v) { return std::atan2(v.x(), v.y()) / kRad; }

TEST(Attitude, MatchesDjiGimbalZyxConvention) {
  for (double yaw : {-180.0, -135.0, -90.0, -30.0, 0.0, 45.0, 90.0, 179.0})
    for (double pitch : {-90.0, -80.0, -60.0, -30.0, 0.0})
      for (double roll : {-180.0, -20.0, 0.0, 5.0, 90.0, 180.0}) {
        const Eigen::Matrix3d ours = WorldFromCamRotation(Attitude{yaw, pitch, roll});
        const Eigen::Matrix3d dji = EnuFromCamByDjiZyx(yaw, pitch, roll);
        EXPECT_LT((ours - dji).norm(), 1e-12) << yaw << " " << pitch << " " << roll;
      }
}

// Nadir (gimbal pitch -90): the optical axis points down and the top of
// the image (-y_cam) points where the yaw says, clockwise from north.
TEST(Attitude, NadirImageTopPointsAlongTheYaw) {
  for (double yaw : {0.0, 90.0, 180.0, -90.0, 30.0}) {
    const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{yaw, -90, 0});
    EXPECT_LT((r.col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12) << yaw;
    const Eigen::Vector3d top = -r.col(1);
    EXPECT_NEAR(top.z(), 0, 1e-12);
    EXPECT_NEAR(std::remainder(HeadingDeg(top) - yaw, 360.0), 0, 1e-9) << yaw;
  }
  // Yaw 90: image top east, image right south.
  const Eigen::Matrix3d east = WorldFromCamRotation(Attitude{90, -90, 0});
  EXPECT_LT((-east.col(1) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_LT((east.col(0) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);
}

// At nadir the gimbal roll turns the camera about its (vertical) optical
// axis like the yaw does (gimbal lock): roll 180 = yaw + 180, the case of
// DJI frames written with GimbalRollDegree=+180.
TEST(Attitude, NadirRollIsAYawAboutTheOpticalAxis) {
  for (double roll : {-90.0, 20.0, 180.0}) {
    const Eigen::Matrix3d a = WorldFromCamRotation(Attitude{40, -90, roll});
    const Eigen::Matrix3d b = WorldFromCamRotation(Attitude{40 + roll, -90, 0});
    EXPECT_LT((a - b).norm(), 1e-12) << roll;
  }
}

// Oblique -60: the optical axis 30 deg from nadir towards the yaw, the
// image top tilted up towards the horizon on the same side.
TEST(Attitude, ObliqueLooksTowardsTheYaw) {
  for (double yaw : {0.0, 90.0, -135.0}) {
    const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{yaw, -60, 0});
    const Eigen::Vector3d axis = r.col(2);
    EXPECT_NEAR(std::acos(-axis.z()) / kRad, 30, 1e-9);
    EXPECT_NEAR(std::remainder(HeadingDeg(axis) - yaw, 360.0), 0, 1e-9);
    EXPECT_NEAR(std::remainder(HeadingDeg(-r.col(1)) - yaw, 360.0), 0, 1e-9);
    EXPECT_GT(-r.col(1).z(), 0);  // image top above the horizontal
  }
}

// Roll: positive = right side down (DJI, aircraft convention), seen on a
// camera looking at the horizon.
TEST(Attitude, PositiveRollTipsTheImageRightSideDown) {
  const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{0, 0, 10});
  EXPECT_NEAR(r.col(0).z(), -std::sin(10 * kRad), 1e-12);
  EXPECT_LT((r.col(2) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-12);  // still north
}

TEST(Attitude, NadirHeadingNorthLooksDownWithImageTopNorth) {
  const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{0, -90, 0});
  EXPECT_LT((r.col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);  // optical axis down
  EXPECT_LT((r.col(1) - Eigen::Vector3d(0, -1, 0)).norm(), 1e-12);  // image down = south
  EXPECT_LT((r.col(0) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);   // image right = east
  EXPECT_NEAR(r.determinant(), 1.0, 1e-12);
}

TEST(Attitude, HorizonLookingEast) {
  const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{90, 0, 0});
  EXPECT_LT((r.col(2) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  EXPECT_LT((r.col(1) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-12);
}

// Any rotation, however close to nadir, comes back exactly (the synthetic
// surveys tilt +-2 deg from nadir).
TEST(Attitude, RoundTripNearNadirIsExact) {
  for (double yaw : {-150.0, 0.0, 75.0})
    for (double pitch : {-90.0, -89.99, -89.0, -88.0, -85.0, -95.0})
      for (double roll : {-170.0, -5.0, 0.0, 2.0, 180.0}) {
        const Eigen::Matrix3d r = WorldFromCamRotation(Attitude{yaw, pitch, roll});
        const Eigen::Matrix3d back = WorldFromCamRotation(AttitudeFromWorldFromCam(r));
        EXPECT_LT((back - r).norm(), 1e-9) << yaw << " " << pitch << " " << roll;
      }
  const Attitude nadir = AttitudeFromWorldFromCam(WorldFromCamRotation(Attitude{30, -90, 20}));
  EXPECT_NEAR(nadir.yaw_deg, 50, 1e-6);
  EXPECT_NEAR(nadir.roll_deg, 0, 1e-6);
}

TEST(Attitude, RoundTrip) {
  for (double yaw : {-170.0, -30.0, 0.0, 45.0, 135.0})
    for (double pitch : {-80.0, -45.0, -10.0})
      for (double roll : {-5.0, 0.0, 3.0}) {
        const Attitude a{yaw, pitch, roll};
        const Attitude b = AttitudeFromWorldFromCam(WorldFromCamRotation(a));
        EXPECT_NEAR(b.pitch_deg, pitch, 1e-9);
        EXPECT_NEAR(b.roll_deg, roll, 1e-9);
        EXPECT_NEAR(std::remainder(b.yaw_deg - yaw, 360.0), 0.0, 1e-9);
      }
}

}  // namespace
}  // namespace evortho
