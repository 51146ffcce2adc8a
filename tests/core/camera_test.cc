#include "core/camera.h"

#include <gtest/gtest.h>

namespace evortho {
namespace {

TEST(Camera, PinholeRoundTrip) {
  Camera cam = PinholeFromFov(640, 480, 60);
  const Eigen::Vector3d p(0.3, -0.2, 2.0);
  const Eigen::Vector2d px = cam.ImgFromCam(p);
  const Eigen::Vector3d ray = cam.CamFromImg(px);
  EXPECT_NEAR(ray.x(), p.x() / p.z(), 1e-12);
  EXPECT_NEAR(ray.y(), p.y() / p.z(), 1e-12);
}

}  // namespace
}  // namespace evortho
