#include "core/attitude.h"

#include <gtest/gtest.h>

namespace evortho {
namespace {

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
