// Ground surfaces. Plane fit: RANSAC (Fischler & Bolles, CACM 1981) on
// vertical residuals, least-squares refit on the inliers.
#include "ortho/surface.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

double HeightGrid::HeightAt(double e, double n) const {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  if (heights.empty()) return nan;
  // Continuous cell coordinates with cell centres at integers.
  const double u = (e - x0) / cell_m - 0.5;
  const double v = (y0 - n) / cell_m - 0.5;
  if (!(u >= -0.5 && v >= -0.5 && u <= heights.cols - 0.5 && v <= heights.rows - 0.5)) return nan;
  const double uc = std::clamp(u, 0.0, heights.cols - 1.0);
  const double vc = std::clamp(v, 0.0, heights.rows - 1.0);
  const int c0 = std::min(static_cast<int>(uc), heights.cols - 1);
  const int r0 = std::min(static_cast<int>(vc), heights.rows - 1);
  const int c1 = std::min(c0 + 1, heights.cols - 1);
  const int r1 = std::min(r0 + 1, heights.rows - 1);
  const double fu = uc - c0, fv = vc - r0;
  const double h00 = heights.at<double>(r0, c0), h01 = heights.at<double>(r0, c1);
  const double h10 = heights.at<double>(r1, c0), h11 = heights.at<double>(r1, c1);
  return (1 - fv) * ((1 - fu) * h00 + fu * h01) + fv * ((1 - fu) * h10 + fu * h11);
}

Surface Surface::Plane(double up_m) { return Plane(up_m, 0, 0); }

Surface Surface::Plane(double a, double b, double c) {
  Surface s;
  s.plane_ = Eigen::Vector3d(a, b, c);
  return s;
}

Surface Surface::Dsm(HeightGrid grid, double fallback_up_m) {
  Surface s = Plane(fallback_up_m);
  s.grid_ = std::move(grid);
  return s;
}

bool PlaneFitOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (min_points < 3) return fail("plane fit: min_points must be >= 3");
  if (!(inlier_threshold_m > 0)) return fail("plane fit: inlier_threshold_m must be > 0");
  if (iterations < 1) return fail("plane fit: iterations must be >= 1");
  if (!(max_tilt_deg > 0 && max_tilt_deg < 90))
    return fail("plane fit: max_tilt_deg must be in (0, 90)");
  if (!(min_inlier_fraction >= 0 && min_inlier_fraction <= 1))
    return fail("plane fit: min_inlier_fraction must be in [0, 1]");
  return true;
}

namespace {

// Least squares z = a + b x + c y.
bool FitPlaneLs(const std::vector<Eigen::Vector3d>& pts, const std::vector<int>& idx,
                Eigen::Vector3d* plane) {
  if (idx.size() < 3) return false;
  Eigen::MatrixXd A(idx.size(), 3);
  Eigen::VectorXd z(idx.size());
  // Centre for conditioning.
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (int i : idx) c += pts[i].head<2>();
  c /= static_cast<double>(idx.size());
  for (size_t k = 0; k < idx.size(); ++k) {
    const auto& p = pts[idx[k]];
    A(k, 0) = 1;
    A(k, 1) = p.x() - c.x();
    A(k, 2) = p.y() - c.y();
    z(k) = p.z();
  }
  const Eigen::Vector3d s = A.colPivHouseholderQr().solve(z);
  if (!s.allFinite()) return false;
  *plane = Eigen::Vector3d(s[0] - s[1] * c.x() - s[2] * c.y(), s[1], s[2]);
  return true;
}

}  // namespace

PlaneFitSummary FitGroundPlane(const PlaneFitOptions& options, const Scene& scene) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  PlaneFitSummary summary;
  std::vector<Eigen::Vector3d> pts;
  for (const auto& p : scene.points)
    if (p.xyz.allFinite()) pts.push_back(p.xyz);
  summary.num_points = static_cast<int>(pts.size());
  auto fallback = [&](const std::string& msg) {
    summary.fitted = false;
    summary.message = msg;
    if (scene.ground_up_m && std::isfinite(*scene.ground_up_m)) {
      summary.plane = Eigen::Vector3d(*scene.ground_up_m, 0, 0);
    } else if (!pts.empty()) {
      std::vector<double> z;
      for (const auto& p : pts) z.push_back(p.z());
      std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
      summary.plane = Eigen::Vector3d(z[z.size() / 2], 0, 0);
      summary.message += "; using the median point height";
    } else {
      throw Error(
          "no ground height: the scene has neither sparse points nor "
          "ground_up_m (give --ground-alt)");
    }
    return summary;
  };
  if (static_cast<int>(pts.size()) < options.min_points)
    return fallback(Str() << "only " << pts.size() << " sparse points");

  std::mt19937 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(pts.size()) - 1);
  const double max_slope = std::tan(options.max_tilt_deg * M_PI / 180.0);
  int best_count = -1;
  Eigen::Vector3d best = Eigen::Vector3d::Zero();
  std::vector<int> sample(3);
  for (int it = 0; it < options.iterations; ++it) {
    for (int k = 0; k < 3; ++k) sample[k] = pick(rng);
    Eigen::Vector3d plane;
    if (!FitPlaneLs(pts, sample, &plane)) continue;
    if (std::hypot(plane[1], plane[2]) > max_slope) continue;
    int count = 0;
    for (const auto& p : pts)
      count += std::abs(p.z() - (plane[0] + plane[1] * p.x() + plane[2] * p.y())) <
               options.inlier_threshold_m;
    if (count > best_count) {
      best_count = count;
      best = plane;
    }
  }
  if (best_count < 3) return fallback("no plane hypothesis within the tilt limit");
  // Refit on inliers twice (the inlier set can grow after the first refit).
  Eigen::Vector3d plane = best;
  std::vector<int> inliers;
  for (int pass = 0; pass < 2; ++pass) {
    inliers.clear();
    for (int i = 0; i < static_cast<int>(pts.size()); ++i) {
      const auto& p = pts[i];
      if (std::abs(p.z() - (plane[0] + plane[1] * p.x() + plane[2] * p.y())) <
          options.inlier_threshold_m)
        inliers.push_back(i);
    }
    Eigen::Vector3d refit;
    if (FitPlaneLs(pts, inliers, &refit)) plane = refit;
  }
  if (std::hypot(plane[1], plane[2]) > max_slope)
    return fallback("fitted plane steeper than max_tilt_deg");
  if (inliers.size() < options.min_inlier_fraction * pts.size()) {
    summary.weak = true;
    summary.num_inliers = static_cast<int>(inliers.size());
    return fallback(Str() << "plane fit weak: " << inliers.size() << " of " << pts.size()
                          << " points within " << options.inlier_threshold_m << " m (< "
                          << 100 * options.min_inlier_fraction << " %)");
  }
  double ss = 0;
  for (int i : inliers) {
    const auto& p = pts[i];
    const double r = p.z() - (plane[0] + plane[1] * p.x() + plane[2] * p.y());
    ss += r * r;
  }
  summary.fitted = true;
  summary.num_inliers = static_cast<int>(inliers.size());
  summary.plane = plane;
  summary.rms_m = inliers.empty() ? 0 : std::sqrt(ss / inliers.size());
  return summary;
}

}  // namespace evortho
