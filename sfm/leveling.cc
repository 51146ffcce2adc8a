#include "sfm/leveling.h"

#include <algorithm>
#include <cmath>
#include <random>

#include <Eigen/Dense>

#include "core/logging.h"
#include "core/rigid3.h"
#include "core/statistics.h"

namespace evortho {
namespace {
constexpr double kPi = 3.14159265358979323846;

// RANSAC plane through points; returns the unit normal (z >= 0) refined by
// least squares on the inliers.
bool FitPlane(const std::vector<Eigen::Vector3d>& pts, double inlier_m, Eigen::Vector3d* normal,
              Eigen::Vector3d* centroid, size_t* num_inliers) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<size_t> pick(0, pts.size() - 1);
  size_t best = 0;
  Eigen::Vector3d best_n(0, 0, 1), best_p = pts[0];
  for (int it = 0; it < 300; ++it) {
    const Eigen::Vector3d a = pts[pick(rng)], b = pts[pick(rng)], c = pts[pick(rng)];
    Eigen::Vector3d n = (b - a).cross(c - a);
    if (n.norm() < 1e-9) continue;
    n.normalize();
    size_t k = 0;
    for (const auto& p : pts) k += std::abs(n.dot(p - a)) < inlier_m ? 1 : 0;
    if (k > best) {
      best = k;
      best_n = n;
      best_p = a;
    }
  }
  std::vector<Eigen::Vector3d> in;
  for (const auto& p : pts)
    if (std::abs(best_n.dot(p - best_p)) < inlier_m) in.push_back(p);
  if (in.size() < 3) return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : in) mean += p;
  mean /= in.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : in) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  Eigen::Vector3d n = es.eigenvectors().col(0);
  if (n.z() < 0) n = -n;
  *normal = n;
  *centroid = mean;
  *num_inliers = in.size();
  return true;
}

}  // namespace

bool LevelingOptions::Check(std::string* error) const {
  if (!(sigma_factor > 0) || min_points < 3 || !(plane_inlier_fraction > 0) ||
      !(max_correction_deg > 0) || !(max_drift_correction_deg >= max_correction_deg) ||
      !(max_drift_correction_deg < 90) || !(max_axis_to_normal_deg >= 0) ||
      !(min_plane_support >= 0 && min_plane_support <= 1)) {
    *error = "invalid levelling options";
    return false;
  }
  return true;
}

LevelingSummary LevelToGround(const LevelingOptions& options, Scene* scene) {
  LevelingSummary s;
  std::vector<Eigen::Vector3d> centres;
  std::vector<double> prior_sigmas;
  for (const auto& im : scene->images) {
    if (!im.HasPose()) continue;
    centres.push_back(CenterInWorld(im.cam_from_world));
    if (im.prior.valid && std::isfinite(im.prior.sigma_m.x()))
      prior_sigmas.push_back(im.prior.sigma_m.x());
  }
  if (centres.size() < 3 || static_cast<int>(scene->points.size()) < options.min_points) {
    s.reason = "too few cameras or points";
    return s;
  }
  Eigen::Vector2d mean2 = Eigen::Vector2d::Zero();
  Eigen::Vector3d mean3 = Eigen::Vector3d::Zero();
  for (const auto& c : centres) {
    mean2 += c.head<2>();
    mean3 += c;
  }
  mean2 /= centres.size();
  mean3 /= centres.size();
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& c : centres) cov += (c.head<2>() - mean2) * (c.head<2>() - mean2).transpose();
  cov /= centres.size();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const double l_min = std::max(0.0, es.eigenvalues()(0)), l_max = es.eigenvalues()(1);
  s.strip_width_ratio = l_max > 0 ? std::sqrt(l_min / l_max) : 1.0;
  // Full width of a uniform spread with this variance: sqrt(12 var).
  const double spread_m = std::max(1.0, std::sqrt(12.0 * l_min));
  double sigma = options.gnss_sigma_m;
  if (!(sigma > 0)) sigma = prior_sigmas.empty() ? 3.0 : Median(prior_sigmas);
  // Tilt is fixed by the vertical positions.
  const double sigma_v = options.gnss_sigma_v_m > 0 ? options.gnss_sigma_v_m : sigma;
  sigma = std::max(sigma, sigma_v);
  s.resolvable_tilt_deg = std::atan(sigma / spread_m) * 180 / kPi;

  std::vector<Eigen::Vector3d> pts;
  std::vector<double> pz;
  for (const auto& p : scene->points) {
    pts.push_back(p.xyz);
    pz.push_back(p.xyz.z());
  }
  std::vector<double> heights;
  for (const auto& c : centres) heights.push_back(c.z());
  const double flying_height = std::max(1.0, Median(heights) - Median(pz));
  Eigen::Vector3d n, centroid;
  size_t num_inliers = 0;
  if (!FitPlane(pts, options.plane_inlier_fraction * flying_height, &n, &centroid, &num_inliers)) {
    s.reason = "no plane in the sparse points";
    return s;
  }
  s.plane_support = double(num_inliers) / pts.size();
  s.tilt_before_deg = std::acos(std::min(1.0, n.z())) * 180 / kPi;
  if (s.tilt_before_deg < options.min_correction_deg) {
    s.reason = "already level";
    return s;
  }
  // Plane through the camera centres (least squares z = a x + b y + c).
  {
    Eigen::MatrixXd A(centres.size(), 3);
    Eigen::VectorXd z(centres.size());
    for (size_t i = 0; i < centres.size(); ++i) {
      A.row(i) << centres[i].x() - mean3.x(), centres[i].y() - mean3.y(), 1.0;
      z(i) = centres[i].z();
    }
    if (l_min > 1.0) {  // a 2D spread: the plane is defined
      const Eigen::Vector3d abc = A.colPivHouseholderQr().solve(z);
      const Eigen::Vector3d cam_n = Eigen::Vector3d(-abc(0), -abc(1), 1.0).normalized();
      s.camera_plane_angle_deg = std::acos(std::min(1.0, std::abs(cam_n.dot(n)))) * 180 / kPi;
    }
  }
  const bool resolvable = s.tilt_before_deg > options.sigma_factor * s.resolvable_tilt_deg;
  const bool drifting = s.camera_plane_angle_deg >= 0 &&
                        s.camera_plane_angle_deg <= options.parallel_tolerance_deg &&
                        sigma_v >= options.min_drift_sigma_v_m;
  if (resolvable && !drifting) {
    s.reason = "tilt is resolved by GNSS (a real slope)";
    return s;
  }
  std::vector<double> axis_angles;
  for (const auto& im : scene->images)
    if (im.HasPose())
      axis_angles.push_back(
          std::acos(std::clamp(-OpticalAxisInWorld(im.cam_from_world).dot(n), -1.0, 1.0)) * 180 /
          kPi);
  s.axis_to_normal_deg = Median(axis_angles, -1);
  const bool tilted_nadir_block = drifting && s.axis_to_normal_deg >= 0 &&
                                  s.axis_to_normal_deg <= options.max_axis_to_normal_deg &&
                                  s.plane_support >= options.min_plane_support;
  if (s.tilt_before_deg >
      (tilted_nadir_block ? options.max_drift_correction_deg : options.max_correction_deg)) {
    s.reason = Str() << "tilt too large to be a GNSS gauge error (cameras " << s.axis_to_normal_deg
                     << " deg from the ground normal, " << 100 * s.plane_support
                     << " % of the points on the plane)";
    return s;
  }
  // Minimal rotation taking the plane normal to up, about the centroid.
  const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(n, Eigen::Vector3d::UnitZ());
  const Eigen::Matrix3d R = q.toRotationMatrix();
  for (auto& im : scene->images) {
    if (!im.HasPose()) continue;
    Rigid3d world_from_cam = im.cam_from_world.Inverse();
    world_from_cam.rotation = (q * world_from_cam.rotation).normalized();
    world_from_cam.translation = R * (world_from_cam.translation - mean3) + mean3;
    im.cam_from_world = world_from_cam.Inverse();
  }
  for (auto& p : scene->points) p.xyz = R * (p.xyz - mean3) + mean3;
  std::vector<double> z;
  for (const auto& p : scene->points) z.push_back(p.xyz.z());
  scene->ground_up_m = Median(z);
  s.applied = true;
  s.rotation_deg = s.tilt_before_deg;
  s.reason = resolvable
                 ? "cameras parallel to the tilted ground with poor GNSS altitude: altitude drift"
                 : "tilt within what GNSS cannot resolve: ground assumed level on average";
  LogInfo("level", Str() << "sparse ground tilted " << s.tilt_before_deg << " deg, GNSS resolves "
                         << s.resolvable_tilt_deg << " deg (sigma " << sigma << " m over "
                         << spread_m << " m): block levelled");
  return s;
}

ComponentLevelingSummary LevelComponentAboutAxis(const std::vector<Rigid3d*>& cam_from_world,
                                                 const std::vector<Eigen::Vector3d*>& points,
                                                 double resolvable_spread_m, int min_points) {
  ComponentLevelingSummary s;
  s.num_points = static_cast<int>(points.size());
  if (cam_from_world.size() < 2) {
    s.reason = "fewer than 2 images";
    s.outcome = ComponentLevelingOutcome::kTooFewImages;
    return s;
  }
  Eigen::Vector3d c_mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> centres;
  for (const Rigid3d* p : cam_from_world) {
    centres.push_back(CenterInWorld(*p));
    c_mean += centres.back() / cam_from_world.size();
  }
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& c : centres) cov += (c - c_mean) * (c - c_mean).transpose() / centres.size();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
  const Eigen::Vector3d axis = es.eigenvectors().col(2);
  s.across_spread_m = std::sqrt(std::max(0.0, es.eigenvalues()(1)));
  if (s.across_spread_m > resolvable_spread_m) {
    s.reason = "centres spread across the line: GNSS fixes the roll";
    s.outcome = ComponentLevelingOutcome::kGnssFixesRoll;
    return s;
  }
  if (s.num_points < min_points) {
    s.reason = "too few points";
    s.outcome = ComponentLevelingOutcome::kTooFewPoints;
    return s;
  }
  std::vector<Eigen::Vector3d> pts;
  std::vector<double> dist;
  for (const Eigen::Vector3d* p : points) {
    pts.push_back(*p);
    dist.push_back((*p - c_mean).norm());
  }
  Eigen::Vector3d n, p_mean;
  size_t num_inliers = 0;
  if (!FitPlane(pts, 0.1 * Median(dist, 1.0), &n, &p_mean, &num_inliers)) {
    s.reason = "no ground plane";
    s.outcome = ComponentLevelingOutcome::kNoGroundPlane;
    return s;
  }
  if (n.dot(c_mean - p_mean) < 0) n = -n;  // towards the cameras
  // Roll about the axis that takes the normal's part across the axis to the
  // part of "up" across the axis.
  const Eigen::Vector3d up(0, 0, 1);
  Eigen::Vector3d n_across = n - n.dot(axis) * axis, up_across = up - up.dot(axis) * axis;
  if (n_across.norm() < 1e-6 || up_across.norm() < 1e-6) {
    s.reason = "line is vertical";
    s.outcome = ComponentLevelingOutcome::kVerticalLine;
    return s;
  }
  n_across.normalize();
  up_across.normalize();
  const double angle = std::atan2(n_across.cross(up_across).dot(axis), n_across.dot(up_across));
  const Eigen::Quaterniond r(Eigen::AngleAxisd(angle, axis));
  for (Rigid3d* p : cam_from_world) {
    const Eigen::Vector3d c = r * (CenterInWorld(*p) - c_mean) + c_mean;
    const Eigen::Quaterniond q = (p->rotation * r.conjugate()).normalized();
    *p = Rigid3d(q, -(q * c));
  }
  for (Eigen::Vector3d* p : points) *p = r * (*p - c_mean) + c_mean;
  s.applied = true;
  s.rotation_deg = angle * 180 / kPi;
  s.reason = "levelled about the line of its centres";
  s.outcome = ComponentLevelingOutcome::kLevelled;
  return s;
}

}  // namespace evortho
