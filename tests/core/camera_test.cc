#include "core/camera.h"

#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include "core/error.h"

namespace evortho {
namespace {

Camera MakeCamera(DistortionModel model) {
  Camera cam;
  cam.width = 1280;
  cam.height = 720;
  cam.fx = 1000;
  cam.fy = 990;
  cam.cx = 640.5;
  cam.cy = 355.25;
  cam.distortion = model;
  if (model == DistortionModel::kRadTan) cam.coeffs = {-0.12, 0.05, 0.001, -0.0008};
  if (model == DistortionModel::kEquidistant) cam.coeffs = {0.02, -0.01, 0.003, -0.001};
  return cam;
}

std::vector<cv::Point3d> GridPoints() {
  std::vector<cv::Point3d> pts;
  for (double x = -0.5; x <= 0.5; x += 0.125)
    for (double y = -0.3; y <= 0.3; y += 0.1) pts.emplace_back(x * 4, y * 4, 4.0);
  return pts;
}

TEST(Camera, PinholeRoundTrip) {
  Camera cam = PinholeFromFov(640, 480, 60);
  const Eigen::Vector3d p(0.3, -0.2, 2.0);
  const Eigen::Vector2d px = cam.ImgFromCam(p);
  const Eigen::Vector3d ray = cam.CamFromImg(px);
  EXPECT_NEAR(ray.x(), p.x() / p.z(), 1e-12);
  EXPECT_NEAR(ray.y(), p.y() / p.z(), 1e-12);
  EXPECT_NEAR(cam.HorizontalFovDeg(), 60.0, 1e-9);
}

TEST(Camera, RadTanMatchesOpenCV) {
  const Camera cam = MakeCamera(DistortionModel::kRadTan);
  const auto pts = GridPoints();
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat dist =
      (cv::Mat_<double>(1, 4) << cam.coeffs[0], cam.coeffs[1], cam.coeffs[2], cam.coeffs[3]);
  std::vector<cv::Point2d> proj;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist, proj);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d px = cam.ImgFromCam(Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z));
    EXPECT_NEAR(px.x(), proj[i].x, 1e-9);
    EXPECT_NEAR(px.y(), proj[i].y, 1e-9);
  }
}

TEST(Camera, EquidistantMatchesOpenCVFisheye) {
  const Camera cam = MakeCamera(DistortionModel::kEquidistant);
  const auto pts = GridPoints();
  cv::Matx33d K(cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Vec4d dist(cam.coeffs[0], cam.coeffs[1], cam.coeffs[2], cam.coeffs[3]);
  std::vector<cv::Point2d> proj;
  cv::fisheye::projectPoints(pts, proj, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, dist);
  for (size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d px = cam.ImgFromCam(Eigen::Vector3d(pts[i].x, pts[i].y, pts[i].z));
    EXPECT_NEAR(px.x(), proj[i].x, 1e-8);
    EXPECT_NEAR(px.y(), proj[i].y, 1e-8);
  }
}

TEST(Camera, UndistortInvertsDistortBothModels) {
  for (auto model : {DistortionModel::kRadTan, DistortionModel::kEquidistant}) {
    const Camera cam = MakeCamera(model);
    for (const auto& p : GridPoints()) {
      const Eigen::Vector3d pc(p.x, p.y, p.z);
      const Eigen::Vector3d ray = cam.CamFromImg(cam.ImgFromCam(pc));
      EXPECT_NEAR(ray.x(), pc.x() / pc.z(), 1e-9);
      EXPECT_NEAR(ray.y(), pc.y() / pc.z(), 1e-9);
    }
  }
}

TEST(Camera, UndistortMatchesOpenCVUndistortPoints) {
  const Camera cam = MakeCamera(DistortionModel::kRadTan);
  cv::Mat K = (cv::Mat_<double>(3, 3) << cam.fx, 0, cam.cx, 0, cam.fy, cam.cy, 0, 0, 1);
  cv::Mat dist =
      (cv::Mat_<double>(1, 4) << cam.coeffs[0], cam.coeffs[1], cam.coeffs[2], cam.coeffs[3]);
  std::vector<cv::Point2d> px = {{100, 80}, {640, 360}, {1200, 700}, {30, 650}};
  std::vector<cv::Point2d> und;
  cv::undistortPoints(
      px, und, K, dist, cv::noArray(), cv::noArray(),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  for (size_t i = 0; i < px.size(); ++i) {
    const Eigen::Vector3d ray = cam.CamFromImg(Eigen::Vector2d(px[i].x, px[i].y));
    EXPECT_NEAR(ray.x(), und[i].x, 1e-6);
    EXPECT_NEAR(ray.y(), und[i].y, 1e-6);
  }
}

TEST(Camera, ValidationAndNames) {
  Camera cam = MakeCamera(DistortionModel::kNone);
  std::string why;
  EXPECT_TRUE(cam.IsValid(&why));
  cam.fx = std::nan("");
  EXPECT_FALSE(cam.IsValid(&why));
  EXPECT_EQ(DistortionModelFromName("radtan"), DistortionModel::kRadTan);
  EXPECT_EQ(DistortionModelFromName("equidistant"), DistortionModel::kEquidistant);
  EXPECT_THROW(DistortionModelFromName("fov"), Error);
}

}  // namespace
}  // namespace evortho
