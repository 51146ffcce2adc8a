#include "sfm/triangulation.h"

#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace evortho {

bool TriangulationOptions::Check(std::string* error) const {
  if (!(min_angle_deg >= 0 && min_angle_deg < 90) || !(max_error_px > 0)) {
    if (error) *error = "triangulation: need 0 <= min_angle_deg < 90 and max_error_px > 0";
    return false;
  }
  return true;
}

bool TriangulateDlt(const std::vector<TriangulationView>& views, Eigen::Vector3d* point_in_world) {
  if (views.size() < 2) return false;
  Eigen::MatrixXd A(2 * views.size(), 4);
  for (size_t k = 0; k < views.size(); ++k) {
    const Eigen::Vector3d ray = views[k].camera->CamFromImg(views[k].pixel).normalized();
    const Eigen::Matrix<double, 3, 4> P = views[k].cam_from_world->ToMatrix().topRows<3>();
    // Rows of [ray]_x P, two independent ones chosen for a unit-norm ray.
    A.row(2 * k) = ray.x() * P.row(2) - ray.z() * P.row(0);
    A.row(2 * k + 1) = ray.y() * P.row(2) - ray.z() * P.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d X = svd.matrixV().col(3);
  if (std::abs(X(3)) < 1e-12) return false;
  *point_in_world = X.head<3>() / X(3);
  return point_in_world->allFinite();
}

double ReprojectionErrorPx(const TriangulationView& v, const Eigen::Vector3d& p) {
  const Eigen::Vector3d pc = (*v.cam_from_world) * p;
  if (pc.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  return (v.camera->ImgFromCam(pc) - v.pixel).norm();
}

double MaxRayAngleDeg(const std::vector<TriangulationView>& views, const Eigen::Vector3d& p) {
  double max_angle = 0;
  std::vector<Eigen::Vector3d> rays;
  for (const auto& v : views) rays.push_back((p - CenterInWorld(*v.cam_from_world)).normalized());
  for (size_t a = 0; a < rays.size(); ++a)
    for (size_t b = a + 1; b < rays.size(); ++b) {
      const double c = std::clamp(rays[a].dot(rays[b]), -1.0, 1.0);
      max_angle = std::max(max_angle, std::acos(c));
    }
  return max_angle * 180.0 / M_PI;
}

bool TriangulateRobust(const TriangulationOptions& o, const std::vector<TriangulationView>& views,
                       Eigen::Vector3d* point, std::vector<char>* inlier) {
  inlier->assign(views.size(), 1);
  std::vector<int> active(views.size());
  for (size_t k = 0; k < views.size(); ++k) active[k] = static_cast<int>(k);
  while (active.size() >= 2) {
    std::vector<TriangulationView> sub;
    for (int k : active) sub.push_back(views[k]);
    if (!TriangulateDlt(sub, point)) return false;
    double worst = 0;
    size_t worst_k = 0;
    for (size_t k = 0; k < active.size(); ++k) {
      const double e = ReprojectionErrorPx(views[active[k]], *point);
      if (!(e <= worst)) {  // also catches inf/NaN
        worst = std::isfinite(e) ? e : std::numeric_limits<double>::max();
        worst_k = k;
      }
    }
    if (worst <= o.max_error_px) {
      if (MaxRayAngleDeg(sub, *point) < o.min_angle_deg) return false;
      inlier->assign(views.size(), 0);
      for (int k : active) (*inlier)[k] = 1;
      return true;
    }
    active.erase(active.begin() + worst_k);
  }
  return false;
}

}  // namespace evortho
