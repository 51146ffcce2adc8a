#include "sfm/rotation_averaging.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <opencv2/calib3d.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/rigid3.h"
#include "core/statistics.h"

namespace evortho {
namespace {

// Polled by Ceres after every iteration: a long solve stops within one
// iteration of a cancellation (Ctrl-C, SIGTERM, a library sink).
class CancelOnRequest : public ceres::IterationCallback {
 public:
  ceres::CallbackReturnType operator()(const ceres::IterationSummary&) override {
    return Sink()->IsCancelled() ? ceres::SOLVER_ABORT : ceres::SOLVER_CONTINUE;
  }
};

constexpr const char* kStage = "rotations";
constexpr double kDegPerRad = 180.0 / 3.14159265358979323846;

double AngleBetweenDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * kDegPerRad;
}

Eigen::Quaterniond FromMatrix(const cv::Mat& R) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = R.at<double>(r, c);
  return Eigen::Quaterniond(m).normalized();
}

// Residual angle (deg) of a pair at rotations (cam_from_world) qa, qb.
double PairResidualDeg(const RelativeRotation& p, const Eigen::Quaterniond& qa,
                       const Eigen::Quaterniond& qb) {
  return RotationAngleDeg(p.b_from_a, qb * qa.conjugate());
}

// log(R_ab_measured^T R_b R_a^T) as an angle-axis vector, divided by the
// loss scale (rad). Parameters in Eigen's quaternion storage (x, y, z, w).
struct RelativeRotationCost {
  RelativeRotationCost(const Eigen::Quaterniond& b_from_a, double inv_scale_rad)
      : measured_inv(b_from_a.conjugate()), inv_scale(inv_scale_rad) {}
  template <typename T>
  bool operator()(const T* q_a, const T* q_b, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> qa(q_a), qb(q_b);
    const Eigen::Quaternion<T> e = measured_inv.cast<T>() * qb * qa.conjugate();
    const T wxyz[4] = {e.w(), e.x(), e.y(), e.z()};
    ceres::QuaternionToAngleAxis(wxyz, residual);
    for (int k = 0; k < 3; ++k) residual[k] *= T(inv_scale);
    return true;
  }
  Eigen::Quaterniond measured_inv;
  double inv_scale;
};

// log(R R0^T) / sigma: the weak gauge prior.
struct RotationPriorCost {
  RotationPriorCost(const Eigen::Quaterniond& initial, double inv_sigma_rad)
      : initial_inv(initial.conjugate()), inv_sigma(inv_sigma_rad) {}
  template <typename T>
  bool operator()(const T* q, T* residual) const {
    Eigen::Map<const Eigen::Quaternion<T>> qq(q);
    const Eigen::Quaternion<T> e = qq * initial_inv.cast<T>();
    const T wxyz[4] = {e.w(), e.x(), e.y(), e.z()};
    ceres::QuaternionToAngleAxis(wxyz, residual);
    for (int k = 0; k < 3; ++k) residual[k] *= T(inv_sigma);
    return true;
  }
  Eigen::Quaterniond initial_inv;
  double inv_sigma;
};

}  // namespace

bool RelativeRotationOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "relative rotations: " + m;
    return false;
  };
  if (min_inliers < 8) return fail("min_inliers must be >= 8");
  if (!(min_baseline_ratio >= 0)) return fail("min_baseline_ratio must be >= 0");
  if (!(homography_inlier_fraction >= 0)) return fail("homography_inlier_fraction must be >= 0");
  if (!(ransac_threshold_px > 0)) return fail("ransac_threshold_px must be > 0");
  if (!(ransac_confidence > 0 && ransac_confidence < 1))
    return fail("ransac_confidence must be in (0, 1)");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  return true;
}

bool RotationAveragingOptions::Check(std::string* error) const {
  if (!relative.Check(error)) return false;
  auto fail = [&](const std::string& m) {
    if (error) *error = "rotation averaging: " + m;
    return false;
  };
  if (!(loss_scale_deg > 0)) return fail("loss_scale_deg must be > 0");
  if (!(prior_sigma_deg > 0)) return fail("prior_sigma_deg must be > 0");
  if (!(max_weight_ratio >= 1)) return fail("max_weight_ratio must be >= 1");
  if (!(max_residual_deg > 0)) return fail("max_residual_deg must be > 0");
  if (max_rounds < 1) return fail("max_rounds must be >= 1");
  if (min_level_pairs < 1) return fail("min_level_pairs must be >= 1");
  if (max_iterations < 1) return fail("max_iterations must be >= 1");
  return true;
}

std::string RotationAveragingSummary::BriefReport() const {
  if (!success) return "rotation averaging skipped: " + message;
  return Str() << relative.num_estimated << " relative rotations (" << relative.num_homography
               << " homography, " << relative.num_essential << " essential; rejected "
               << relative.num_few_inliers << " few inliers, " << relative.num_short_baseline
               << " short baseline, " << relative.num_failed << " failed), " << num_pairs_used
               << " used, " << num_pairs_rejected << " rejected as outliers; " << num_images
               << " rotations, median residual " << median_residual_before_deg << " -> "
               << median_residual_after_deg << " deg, change median " << median_change_deg
               << " max " << max_change_deg << " deg, level " << level_correction_deg << " deg, "
               << rounds << " rounds, " << iterations << " iterations, " << seconds << " s";
}

bool EstimateRelativeRotation(const RelativeRotationOptions& options, const Camera& camera_a,
                              const Camera& camera_b, const ImageFeatures& features_a,
                              const ImageFeatures& features_b, const TwoViewGeometry& geometry,
                              const Eigen::Quaterniond& b_from_a_prior,
                              const Eigen::Vector3d& down_in_a, const Eigen::Vector3d& down_in_b,
                              RelativeRotation* result, std::string* why) {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  const int m = static_cast<int>(geometry.inliers.size());
  if (m < options.min_inliers) return fail("few inliers");
  std::vector<cv::Point2d> pa, pb;
  pa.reserve(m);
  pb.reserve(m);
  for (const auto& [ia, ib] : geometry.inliers) {
    if (ia < 0 || ia >= static_cast<int>(features_a.size()) || ib < 0 ||
        ib >= static_cast<int>(features_b.size()))
      return fail("inlier index out of range");
    const Eigen::Vector3d xa = camera_a.CamFromImg(features_a.keypoints[ia].cast<double>());
    const Eigen::Vector3d xb = camera_b.CamFromImg(features_b.keypoints[ib].cast<double>());
    if (!xa.allFinite() || !xb.allFinite()) continue;
    pa.emplace_back(xa.x(), xa.y());
    pb.emplace_back(xb.x(), xb.y());
  }
  if (static_cast<int>(pa.size()) < options.min_inliers) return fail("few inliers");
  const double focal = 0.25 * (camera_a.fx + camera_a.fy + camera_b.fx + camera_b.fy);
  const double threshold = options.ransac_threshold_px / focal;
  const cv::Mat identity = cv::Mat::eye(3, 3, CV_64F);
  const bool use_h = geometry.num_homography_inliers > 0 &&
                     geometry.num_homography_inliers >=
                         options.homography_inlier_fraction * geometry.num_fundamental_inliers;
  RelativeRotation out;
  out.image_a = geometry.image_a;
  out.image_b = geometry.image_b;
  try {
    std::vector<uchar> mask;
    if (use_h) {
      const cv::Mat H = cv::findHomography(pa, pb, cv::USAC_ACCURATE, threshold, mask, 10000,
                                           options.ransac_confidence);
      if (H.rows != 3 || H.cols != 3) return fail("homography failed");
      out.num_inliers = cv::countNonZero(mask);
      if (out.num_inliers < options.min_inliers) return fail("few inliers");
      std::vector<cv::Mat> Rs, ts, ns;
      const int count = cv::decomposeHomographyMat(H, identity, Rs, ts, ns);
      double best = 1e300;
      for (int k = 0; k < count; ++k) {
        const Eigen::Quaterniond q = FromMatrix(Rs[k]);
        Eigen::Vector3d n(ns[k].at<double>(0), ns[k].at<double>(1), ns[k].at<double>(2));
        const Eigen::Vector3d t(ts[k].at<double>(0), ts[k].at<double>(1), ts[k].at<double>(2));
        double score = RotationAngleDeg(q, b_from_a_prior);
        // The plane normal is meaningless for a (nearly) pure rotation.
        const bool has_normal = n.norm() > 0.5 && t.norm() > 1e-3;
        if (has_normal) {
          n.normalize();
          if (n.dot(down_in_a) <= 0) continue;  // plane behind camera a
          score += AngleBetweenDeg(n, down_in_a) + AngleBetweenDeg(q * n, down_in_b);
        }
        if (score < best) {
          best = score;
          out.b_from_a = q;
          // A normal from a short baseline is too noisy to level with.
          out.normal_in_a = has_normal && t.norm() > 0.05 ? n : Eigen::Vector3d::Zero();
          out.baseline_over_depth = t.norm();
        }
      }
      if (best == 1e300) return fail("no homography decomposition in front of the camera");
      out.model = TwoViewModel::kHomography;
    } else {
      cv::Mat E = cv::findEssentialMat(pa, pb, identity, cv::USAC_ACCURATE,
                                       options.ransac_confidence, threshold, 10000, mask);
      if (E.rows < 3 || E.cols != 3) return fail("essential matrix failed");
      if (E.rows > 3) E = E.rowRange(0, 3).clone();
      cv::Mat R, t;
      out.num_inliers = cv::recoverPose(E, pa, pb, identity, R, t, mask);
      if (out.num_inliers < options.min_inliers) return fail("few inliers");
      out.b_from_a = FromMatrix(R);
      out.model = TwoViewModel::kFundamental;
    }
  } catch (const cv::Exception& e) {
    return fail(std::string("OpenCV: ") + e.what());
  }
  if (!out.b_from_a.coeffs().allFinite()) return fail("non-finite rotation");
  *result = out;
  return true;
}

std::vector<RelativeRotation> EstimateRelativeRotations(
    const RelativeRotationOptions& options, const Scene& scene,
    const std::vector<ImageFeatures>& features, const std::vector<TwoViewGeometry>& geometries,
    const std::vector<char>& active, double ground_up_m, RelativeRotationSummary* summary) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  const int n = static_cast<int>(scene.images.size());
  EVORTHO_CHECK(static_cast<int>(features.size()) == n);
  EVORTHO_CHECK(static_cast<int>(active.size()) == n);
  Timer timer;
  RelativeRotationSummary s;
  enum Outcome : char { kOk, kFew, kShort, kFailed, kSkipped };
  const int m = static_cast<int>(geometries.size());
  std::vector<RelativeRotation> results(m);
  std::vector<char> outcome(m, kSkipped);
  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();
  ProgressCounter progress(kStage, m);
#pragma omp parallel for schedule(dynamic, 4) num_threads(threads)
  for (int g = 0; g < m; ++g) {
    const TwoViewGeometry& geo = geometries[g];
    progress.Step();
    if (!geo.verified() || geo.image_a < 0 || geo.image_a >= n || geo.image_b < 0 ||
        geo.image_b >= n || !active[geo.image_a] || !active[geo.image_b])
      continue;
    const Image& ia = scene.images[geo.image_a];
    const Image& ib = scene.images[geo.image_b];
    if (static_cast<int>(geo.inliers.size()) < options.min_inliers) {
      outcome[g] = kFew;
      continue;
    }
    const bool use_h = geo.num_homography_inliers > 0 &&
                       geo.num_homography_inliers >=
                           options.homography_inlier_fraction * geo.num_fundamental_inliers;
    // The essential matrix needs a baseline; a homography of a short
    // baseline is close to the pure rotation and still well determined.
    const Eigen::Vector3d ca = CenterInWorld(ia.cam_from_world);
    const Eigen::Vector3d cb = CenterInWorld(ib.cam_from_world);
    const double height = 0.5 * (ca.z() + cb.z()) - ground_up_m;
    if (!use_h && height > 0 && (ca - cb).norm() < options.min_baseline_ratio * height) {
      outcome[g] = kShort;
      continue;
    }
    const Eigen::Quaterniond& qa = ia.cam_from_world.rotation;
    const Eigen::Quaterniond& qb = ib.cam_from_world.rotation;
    const Eigen::Vector3d down(0, 0, -1);
    std::string why;
    const bool ok = EstimateRelativeRotation(options, scene.cameras.at(ia.camera_id),
                                             scene.cameras.at(ib.camera_id), features[geo.image_a],
                                             features[geo.image_b], geo, qb * qa.conjugate(),
                                             qa * down, qb * down, &results[g], &why);
    outcome[g] = ok ? kOk : (why == "few inliers" ? kFew : kFailed);
  }
  progress.Finish();
  std::vector<RelativeRotation> out;
  for (int g = 0; g < m; ++g) {
    if (outcome[g] == kSkipped) continue;
    ++s.num_pairs;
    switch (outcome[g]) {
      case kOk:
        out.push_back(results[g]);
        ++(results[g].model == TwoViewModel::kHomography ? s.num_homography : s.num_essential);
        break;
      case kFew:
        ++s.num_few_inliers;
        break;
      case kShort:
        ++s.num_short_baseline;
        break;
      default:
        ++s.num_failed;
        break;
    }
  }
  s.num_estimated = static_cast<int>(out.size());
  s.seconds = timer.ElapsedSeconds();
  if (summary) *summary = s;
  return out;
}

RotationAveragingSummary AverageRotations(const RotationAveragingOptions& options,
                                          const std::vector<RelativeRotation>& pairs,
                                          const std::vector<char>& free_image,
                                          std::vector<Eigen::Quaterniond>* cam_from_world,
                                          std::vector<char>* pair_used) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  RotationAveragingSummary s;
  const int n = static_cast<int>(cam_from_world->size());
  EVORTHO_CHECK(static_cast<int>(free_image.size()) == n);
  const std::vector<Eigen::Quaterniond> initial = *cam_from_world;
  for (const auto& q : initial)
    if (!q.coeffs().allFinite()) throw Error("rotation averaging: non-finite initial rotation");
  const int m = static_cast<int>(pairs.size());
  std::vector<char> used(m, 0);
  std::vector<double> inliers, before;
  for (int k = 0; k < m; ++k) {
    const auto& p = pairs[k];
    EVORTHO_CHECK(p.image_a >= 0 && p.image_a < n && p.image_b >= 0 && p.image_b < n);
    if (p.image_a == p.image_b || !(free_image[p.image_a] || free_image[p.image_b])) continue;
    used[k] = 1;
    inliers.push_back(std::max(1, p.num_inliers));
    before.push_back(PairResidualDeg(p, initial[p.image_a], initial[p.image_b]));
  }
  s.median_residual_before_deg = Median(before, 0);
  const double median_inliers = std::max(1.0, Median(inliers, 0));
  auto weight = [&](const RelativeRotation& p) {
    const double r = std::max(1, p.num_inliers) / median_inliers;
    return std::clamp(r, 1.0 / options.max_weight_ratio, options.max_weight_ratio);
  };
  const double inv_scale = kDegPerRad / options.loss_scale_deg;
  const double inv_prior = kDegPerRad / options.prior_sigma_deg;
  std::vector<Eigen::Quaterniond> q = initial;
  for (int round = 0; round < options.max_rounds; ++round) {
    q = initial;  // re-solve from the start without the rejected pairs
    ceres::Problem problem;
    std::vector<char> in_problem(n, 0);
    auto add_block = [&](int i) {
      if (in_problem[i]) return;
      in_problem[i] = 1;
      problem.AddParameterBlock(q[i].coeffs().data(), 4, new ceres::EigenQuaternionManifold);
      if (!free_image[i]) {
        problem.SetParameterBlockConstant(q[i].coeffs().data());
      } else {
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<RotationPriorCost, 3, 4>(
                                     new RotationPriorCost(initial[i], inv_prior)),
                                 nullptr, q[i].coeffs().data());
      }
    };
    int num_used = 0;
    for (int k = 0; k < m; ++k) {
      if (!used[k]) continue;
      const auto& p = pairs[k];
      add_block(p.image_a);
      add_block(p.image_b);
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<RelativeRotationCost, 3, 4, 4>(
              new RelativeRotationCost(p.b_from_a, inv_scale)),
          new ceres::ScaledLoss(new ceres::CauchyLoss(1.0), weight(p), ceres::TAKE_OWNERSHIP),
          q[p.image_a].coeffs().data(), q[p.image_b].coeffs().data());
      ++num_used;
    }
    s.rounds = round + 1;
    if (num_used == 0) break;
    ceres::Solver::Summary cs;
    ceres::Solver::Options solver;
    solver.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver.max_num_iterations = options.max_iterations;
    solver.num_threads = 1;
    solver.logging_type = ceres::SILENT;
    solver.minimizer_progress_to_stdout = false;
    CancelOnRequest cancel;
    solver.callbacks.push_back(&cancel);
    ceres::Solve(solver, &problem, &cs);
    ThrowIfCancelled();
    s.iterations += static_cast<int>(cs.iterations.size());
    if (!cs.IsSolutionUsable()) {
      *cam_from_world = initial;
      s.success = false;
      s.message = "Ceres: " + cs.message;
      s.seconds = timer.ElapsedSeconds();
      return s;
    }
    for (auto& qq : q) qq.normalize();
    int rejected = 0;
    for (int k = 0; k < m; ++k) {
      if (!used[k]) continue;
      const auto& p = pairs[k];
      if (PairResidualDeg(p, q[p.image_a], q[p.image_b]) > options.max_residual_deg) {
        used[k] = 0;
        ++rejected;
      }
    }
    s.num_pairs_rejected += rejected;
    if (rejected == 0) break;
    if (round + 1 == options.max_rounds) {
      // The last solve still contained pairs now rejected: keep it (they
      // were down-weighted by the loss) but say so in the counts.
      LogWarning(kStage, Str() << rejected << " pairs above " << options.max_residual_deg
                               << " deg after the last round");
    }
  }
  std::vector<double> after, change;
  std::vector<char> touched(n, 0);
  for (int k = 0; k < m; ++k) {
    if (!used[k]) continue;
    const auto& p = pairs[k];
    after.push_back(PairResidualDeg(p, q[p.image_a], q[p.image_b]));
    touched[p.image_a] = touched[p.image_b] = 1;
    ++s.num_pairs_used;
  }
  for (int i = 0; i < n; ++i) {
    if (!free_image[i]) {
      q[i] = initial[i];
      continue;
    }
    if (!touched[i]) continue;
    ++s.num_images;
    change.push_back(RotationAngleDeg(q[i], initial[i]));
  }
  s.median_residual_after_deg = Median(after, 0);
  s.median_change_deg = Median(change, 0);
  s.max_change_deg = change.empty() ? 0 : *std::max_element(change.begin(), change.end());
  *cam_from_world = q;
  if (pair_used) *pair_used = used;
  s.success = s.num_pairs_used > 0;
  if (!s.success) s.message = "no usable pair";
  s.seconds = timer.ElapsedSeconds();
  return s;
}

RotationAveragingSummary RefineRotations(const RotationAveragingOptions& options,
                                         const std::vector<ImageFeatures>& features,
                                         const std::vector<TwoViewGeometry>& geometries,
                                         const std::vector<char>& active, double ground_up_m,
                                         Scene* scene) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  const int n = static_cast<int>(scene->images.size());
  EVORTHO_CHECK(static_cast<int>(active.size()) == n);
  RelativeRotationSummary rs;
  const auto pairs = EstimateRelativeRotations(options.relative, *scene, features, geometries,
                                               active, ground_up_m, &rs);
  std::vector<char> free_image(n, 0);
  std::vector<Eigen::Quaterniond> q(n);
  for (int i = 0; i < n; ++i) {
    q[i] = scene->images[i].cam_from_world.rotation;
    free_image[i] =
        active[i] && !(options.hold_given_attitudes && scene->images[i].attitude.has_value());
  }
  RotationAveragingSummary s;
  if (pairs.empty()) {
    s.message = "no relative rotation could be estimated";
  } else {
    std::vector<char> used;
    s = AverageRotations(options, pairs, free_image, &q, &used);
    // Levelling: the measured ground normals, carried to the world by the
    // averaged rotations, should point down.
    int num_held = 0;
    for (int i = 0; i < n; ++i) num_held += active[i] && !free_image[i];
    if (s.success && options.level_with_ground_normals && num_held == 0) {
      std::vector<Eigen::Vector3d> normals;
      std::vector<double> weights;  // the normal's error ~ 1 / baseline
      for (size_t k = 0; k < pairs.size(); ++k) {
        const auto& p = pairs[k];
        if (!used[k] || p.normal_in_a.squaredNorm() < 0.25) continue;
        normals.push_back(q[p.image_a].conjugate() * p.normal_in_a);
        normals.push_back(q[p.image_b].conjugate() * (p.b_from_a * p.normal_in_a));
        const double w = p.baseline_over_depth * p.baseline_over_depth * p.num_inliers;
        weights.push_back(w);
        weights.push_back(w);
      }
      if (static_cast<int>(normals.size()) >= 2 * options.min_level_pairs) {
        // Mean direction, then again without normals > 3x the median
        // deviation (pairs over relief).
        Eigen::Vector3d mean = Eigen::Vector3d::Zero();
        for (size_t k = 0; k < normals.size(); ++k) mean += weights[k] * normals[k];
        mean.normalize();
        std::vector<double> dev;
        for (const auto& v : normals) dev.push_back(AngleBetweenDeg(v, mean));
        const double limit = 3 * std::max(Median(dev, 0), 0.05);
        Eigen::Vector3d robust = Eigen::Vector3d::Zero();
        for (size_t k = 0; k < normals.size(); ++k)
          if (dev[k] <= limit) robust += weights[k] * normals[k];
        if (robust.norm() > 0) mean = robust.normalized();
        // world' = G world; cam_from_world' = cam_from_world G^T.
        const Eigen::Quaterniond g =
            Eigen::Quaterniond::FromTwoVectors(mean, Eigen::Vector3d(0, 0, -1));
        s.level_correction_deg = RotationAngleDeg(g, Eigen::Quaterniond::Identity());
        for (int i = 0; i < n; ++i)
          if (free_image[i]) q[i] = (q[i] * g.conjugate()).normalized();
      }
    }
  }
  s.relative = rs;
  if (s.success) {
    const Eigen::Vector3d z(0, 0, 1);
    for (int i = 0; i < n; ++i) {
      if (!free_image[i]) continue;
      Image& im = scene->images[i];
      Eigen::Vector3d c = CenterInWorld(im.cam_from_world);
      if (options.keep_principal_ground_point) {
        const double h = c.z() - ground_up_m;
        const Eigen::Vector3d d0 = im.cam_from_world.rotation.conjugate() * z;
        const Eigen::Vector3d d1 = q[i].conjugate() * z;
        // Only for rays that point clearly down (near-nadir views).
        if (h > 0 && d0.z() < -0.5 && d1.z() < -0.5) {
          const Eigen::Vector3d ground_point = c + d0 * (-h / d0.z());
          c = ground_point + d1 * (h / d1.z());
        }
      }
      im.cam_from_world = Rigid3d(q[i], -(q[i] * c));
    }
  }
  s.seconds = timer.ElapsedSeconds();
  if (s.success)
    LogInfo(kStage, s.BriefReport());
  else
    LogWarning(kStage, s.BriefReport());
  return s;
}

}  // namespace evortho
