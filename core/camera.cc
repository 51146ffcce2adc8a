#include "core/camera.h"

#include <Eigen/Dense>

#include "core/error.h"

namespace evortho {

std::string DistortionModelName(DistortionModel model) {
  switch (model) {
    case DistortionModel::kNone:
      return "none";
    case DistortionModel::kRadTan:
      return "radtan";
    case DistortionModel::kEquidistant:
      return "equidistant";
  }
  return "none";
}

DistortionModel DistortionModelFromName(const std::string& name) {
  if (name == "none" || name == "pinhole" || name.empty()) return DistortionModel::kNone;
  if (name == "radtan" || name == "plumb_bob") return DistortionModel::kRadTan;
  if (name == "equidistant" || name == "fisheye") return DistortionModel::kEquidistant;
  throw Error("unknown distortion model '" + name + "' (expected radtan, equidistant or none)");
}

Eigen::Vector2d Camera::Distort(const Eigen::Vector2d& n) const {
  Eigen::Vector2d d;
  DistortNormalized(distortion, coeffs.data(), n.x(), n.y(), &d.x(), &d.y());
  return d;
}

Eigen::Vector2d Camera::Undistort(const Eigen::Vector2d& distorted) const {
  if (distortion == DistortionModel::kNone) return distorted;
  Eigen::Vector2d n = distorted;
  for (int iter = 0; iter < 30; ++iter) {
    const Eigen::Vector2d f = Distort(n) - distorted;
    if (f.squaredNorm() < 1e-24) break;
    // Numeric Jacobian: cheap and robust for both models.
    constexpr double kEps = 1e-7;
    Eigen::Matrix2d J;
    J.col(0) = (Distort(n + Eigen::Vector2d(kEps, 0)) - Distort(n)) / kEps;
    J.col(1) = (Distort(n + Eigen::Vector2d(0, kEps)) - Distort(n)) / kEps;
    n -= J.partialPivLu().solve(f);
  }
  return n;
}

Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d d = Distort(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
  return Eigen::Vector2d(fx * d.x() + cx, fy * d.y() + cy);
}

Eigen::Vector3d Camera::CamFromImg(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d n = Undistort(Eigen::Vector2d((px.x() - cx) / fx, (px.y() - cy) / fy));
  return Eigen::Vector3d(n.x(), n.y(), 1.0);
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

bool Camera::IsValid(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (width <= 0 || height <= 0) return fail("resolution must be positive");
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy))
    return fail("focal lengths must be positive and finite");
  if (!std::isfinite(cx) || !std::isfinite(cy)) return fail("principal point must be finite");
  for (double c : coeffs)
    if (!std::isfinite(c)) return fail("distortion coefficients must be finite");
  return true;
}

Camera PinholeFromFov(int width, int height, double hfov_deg) {
  Camera cam;
  cam.width = width;
  cam.height = height;
  cam.fx = cam.fy = 0.5 * width / std::tan(0.5 * hfov_deg * 3.14159265358979323846 / 180.0);
  cam.cx = 0.5 * (width - 1);
  cam.cy = 0.5 * (height - 1);
  return cam;
}

}  // namespace evortho
