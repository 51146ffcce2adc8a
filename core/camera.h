// Pinhole camera with radial-tangential (Brown-Conrady, Kalibr "radtan") or
// equidistant (Kannala-Brandt, Kalibr "equidistant") distortion.
// Image convention: pixel centres at integer coordinates, x right, y down;
// camera frame: x right, y down, z forward (OpenCV).
#pragma once

#include <array>
#include <cmath>
#include <string>

#include <Eigen/Core>

namespace evortho {

enum class DistortionModel { kNone, kRadTan, kEquidistant };

std::string DistortionModelName(DistortionModel model);
// Accepts the Kalibr names "none", "radtan", "equidistant" (and "pinhole").
DistortionModel DistortionModelFromName(const std::string& name);

// Applies distortion to normalised coordinates (u, v) = (x/z, y/z).
// Templated so that Ceres cost functions can use it with Jets.
// radtan: coeffs k1 k2 p1 p2; equidistant: k1 k2 k3 k4.
template <typename T>
void DistortNormalized(DistortionModel model, const T* coeffs, const T& u, const T& v, T* ud,
                       T* vd) {
  using std::atan;
  using std::sqrt;
  switch (model) {
    case DistortionModel::kNone:
      *ud = u;
      *vd = v;
      return;
    case DistortionModel::kRadTan: {
      const T k1 = coeffs[0], k2 = coeffs[1], p1 = coeffs[2], p2 = coeffs[3];
      const T u2 = u * u, v2 = v * v, uv = u * v, r2 = u2 + v2;
      const T radial = T(1) + k1 * r2 + k2 * r2 * r2;
      *ud = u * radial + T(2) * p1 * uv + p2 * (r2 + T(2) * u2);
      *vd = v * radial + T(2) * p2 * uv + p1 * (r2 + T(2) * v2);
      return;
    }
    case DistortionModel::kEquidistant: {
      const T r2 = u * u + v * v;
      if (r2 < T(1e-16)) {
        *ud = u;
        *vd = v;
        return;
      }
      const T r = sqrt(r2);
      const T theta = atan(r);
      const T t2 = theta * theta;
      const T t4 = t2 * t2;
      const T theta_d = theta * (T(1) + coeffs[0] * t2 + coeffs[1] * t4 + coeffs[2] * t4 * t2 +
                                 coeffs[3] * t4 * t4);
      const T scale = theta_d / r;
      *ud = u * scale;
      *vd = v * scale;
      return;
    }
  }
}

struct Camera {
  int camera_id = 0;
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
  DistortionModel distortion = DistortionModel::kNone;
  std::array<double, 4> coeffs{0, 0, 0, 0};

  // Pixel from a point in the camera frame (z > 0 required by the caller).
  Eigen::Vector2d ImgFromCam(const Eigen::Vector3d& point_in_cam) const;
  // Normalised, undistorted ray (x, y, 1) from a pixel.
  Eigen::Vector3d CamFromImg(const Eigen::Vector2d& pixel) const;

  Eigen::Vector2d Distort(const Eigen::Vector2d& normalized) const;
  // Inverse of Distort by Gauss-Newton iterations.
  Eigen::Vector2d Undistort(const Eigen::Vector2d& distorted) const;

  Eigen::Matrix3d K() const;
  bool IsValid(std::string* error) const;
  // Horizontal field of view in degrees (pinhole approximation).
  double HorizontalFovDeg() const {
    return 2.0 * std::atan(0.5 * width / fx) * 180.0 / 3.14159265358979323846;
  }
};

// A pinhole camera from image size and horizontal field of view.
Camera PinholeFromFov(int width, int height, double hfov_deg);

}  // namespace evortho
