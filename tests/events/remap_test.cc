#include "events/remap.h"

#include <cmath>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

namespace evortho {
namespace {

Camera MakeCamera(int w, int h, double f, DistortionModel model, std::array<double, 4> coeffs) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = f;
  c.fy = f * 1.01;
  c.cx = 0.5 * w - 0.3;
  c.cy = 0.5 * h + 0.7;
  c.distortion = model;
  c.coeffs = coeffs;
  return c;
}

Rigid3d Extrinsics() {
  // cam1_from_cam0: ~1 degree rotation, a few cm offset (the simulator rig).
  const Eigen::Quaterniond q(
      Eigen::AngleAxisd(0.017, Eigen::Vector3d(0.3, -0.5, 0.8).normalized()));
  return Rigid3d(q, Eigen::Vector3d(0.05, -0.03, 0.01));
}

TEST(GroundPlaneRemap, MatchesPlaneHomographyForPinholes) {
  const Camera cam0 = MakeCamera(160, 120, 150, DistortionModel::kNone, {0, 0, 0, 0});
  const Camera cam1 = MakeCamera(200, 150, 170, DistortionModel::kNone, {0, 0, 0, 0});
  const Rigid3d t10 = Extrinsics();
  const double d = 35.0;
  const cv::Mat map = GroundPlaneRemapMap(cam0, cam1, t10, d);
  // H = K1 (R + t n^T / d) K0^-1 with n = (0, 0, 1) in cam0.
  const Eigen::Vector3d n(0, 0, 1);
  const Eigen::Matrix3d H =
      cam1.K() * (t10.rotation.toRotationMatrix() + t10.translation * n.transpose() / d) *
      cam0.K().inverse();
  double max_err = 0;
  for (int y = 0; y < cam0.height; y += 7) {
    for (int x = 0; x < cam0.width; x += 7) {
      const Eigen::Vector3d h = H * Eigen::Vector3d(x, y, 1);
      const cv::Vec2f m = map.at<cv::Vec2f>(y, x);
      max_err = std::max(max_err, std::hypot(m[0] - h.x() / h.z(), m[1] - h.y() / h.z()));
    }
  }
  EXPECT_LT(max_err, 1e-3);
}

// Ground texture (metres in the cam0 frame's plane z = d).
double Texture(double x, double y) {
  return 0.5 + 0.2 * std::sin(x / 0.9) + 0.2 * std::cos(y / 0.7 + 0.3 * x);
}

TEST(GroundPlaneRemap, RemappedDistortedRgbMatchesDirectRender) {
  const Camera cam0 =
      MakeCamera(160, 120, 150, DistortionModel::kRadTan, {-0.15, 0.05, 0.001, -0.002});
  const Camera cam1 =
      MakeCamera(200, 150, 170, DistortionModel::kRadTan, {0.1, -0.02, -0.001, 0.001});
  const Rigid3d t10 = Extrinsics();
  const Eigen::Matrix3d r01 = t10.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d t01 = -(r01 * t10.translation);
  const double d = 40.0;
  // Render the plane in cam1 (RGB) through its distortion.
  cv::Mat rgb(cam1.height, cam1.width, CV_32F);
  for (int y = 0; y < cam1.height; ++y) {
    for (int x = 0; x < cam1.width; ++x) {
      const Eigen::Vector3d ray1 = cam1.CamFromImg(Eigen::Vector2d(x, y));
      const Eigen::Vector3d dir0 = r01 * ray1;
      const double s = (d - t01.z()) / dir0.z();
      const Eigen::Vector3d p0 = dir0 * s + t01;
      rgb.at<float>(y, x) = static_cast<float>(Texture(p0.x(), p0.y()));
    }
  }
  // Remap into cam0 and compare with the direct render in cam0.
  cv::Mat valid;
  const cv::Mat remapped = ApplyRemap(rgb, GroundPlaneRemapMap(cam0, cam1, t10, d), &valid);
  double max_err = 0;
  int checked = 0;
  for (int y = 2; y < cam0.height - 2; ++y) {
    for (int x = 2; x < cam0.width - 2; ++x) {
      if (!valid.at<uint8_t>(y, x)) continue;
      const Eigen::Vector3d p0 = cam0.CamFromImg(Eigen::Vector2d(x, y)) * d;
      const double err = std::abs(remapped.at<float>(y, x) - Texture(p0.x(), p0.y()));
      max_err = std::max(max_err, err);
      ++checked;
    }
  }
  EXPECT_GT(checked, 0.9 * cam0.width * cam0.height);
  // Bilinear interpolation of a texture with ~0.25 px^-1 slope: < 0.02.
  EXPECT_LT(max_err, 0.02);
}

TEST(Undistort, MapInvertsDistortion) {
  const Camera cam =
      MakeCamera(160, 120, 150, DistortionModel::kRadTan, {-0.2, 0.05, 0.001, -0.002});
  const Camera pin = PinholeOf(cam);
  EXPECT_EQ(pin.distortion, DistortionModel::kNone);
  const cv::Mat map = UndistortMap(cam, pin);
  // A pinhole pixel's map value, undistorted again, is that pinhole pixel.
  for (int y = 5; y < 120; y += 20) {
    for (int x = 5; x < 160; x += 20) {
      const cv::Vec2f m = map.at<cv::Vec2f>(y, x);
      const Eigen::Vector3d ray = cam.CamFromImg(Eigen::Vector2d(m[0], m[1]));
      const Eigen::Vector2d back = pin.ImgFromCam(ray);
      EXPECT_NEAR(back.x(), x, 1e-2);
      EXPECT_NEAR(back.y(), y, 1e-2);
    }
  }
}

}  // namespace
}  // namespace evortho
