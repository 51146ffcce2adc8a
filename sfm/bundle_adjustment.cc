#include "sfm/bundle_adjustment.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <set>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "sfm/height_priors_internal.h"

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

// Intrinsics block: f, cx, cy, k1, k2. fy = f * aspect; the remaining two
// distortion coefficients stay fixed.
constexpr int kNumIntrinsics = 5;

struct ReprojectionCost {
  ReprojectionCost(const Eigen::Vector2d& obs, DistortionModel model, double aspect,
                   double c2, double c3)
      : obs_(obs), model_(model), aspect_(aspect), c2_(c2), c3_(c3) {}

  template <typename T>
  bool operator()(const T* q_cw, const T* center, const T* intr, const T* X,
                  T* residual) const {
    const T d[3] = {X[0] - center[0], X[1] - center[1], X[2] - center[2]};
    T p[3];
    ceres::QuaternionRotatePoint(q_cw, d, p);
    // Points behind the camera give a large but finite residual.
    const T z = p[2] > T(1e-6) ? p[2] : T(1e-6);
    const T u = p[0] / z, v = p[1] / z;
    const T coeffs[4] = {intr[3], intr[4], T(c2_), T(c3_)};
    T ud = T(0), vd = T(0);
    DistortNormalized(model_, coeffs, u, v, &ud, &vd);
    residual[0] = intr[0] * ud + intr[1] - T(obs_.x());
    residual[1] = intr[0] * T(aspect_) * vd + intr[2] - T(obs_.y());
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector2d& obs, DistortionModel model,
                                     double aspect, double c2, double c3) {
    return new ceres::AutoDiffCostFunction<ReprojectionCost, 2, 4, 3, kNumIntrinsics, 3>(
        new ReprojectionCost(obs, model, aspect, c2, c3));
  }

  Eigen::Vector2d obs_;
  DistortionModel model_;
  double aspect_, c2_, c3_;
};

// (optical axis in the world - prior axis) / sigma: a weak attitude prior
// that holds the tilt, not the heading.
struct AxisPriorCost {
  AxisPriorCost(const Eigen::Vector3d& axis_in_world, double sigma_rad)
      : axis_(axis_in_world.normalized()), inv_sigma_(1.0 / sigma_rad) {}
  template <typename T>
  bool operator()(const T* q_cw, T* residual) const {
    const T q_wc[4] = {q_cw[0], -q_cw[1], -q_cw[2], -q_cw[3]};
    const T z[3] = {T(0), T(0), T(1)};
    T a[3];
    ceres::UnitQuaternionRotatePoint(q_wc, z, a);
    for (int k = 0; k < 3; ++k) residual[k] = (a[k] - T(axis_(k))) * T(inv_sigma_);
    return true;
  }
  Eigen::Vector3d axis_;
  double inv_sigma_;
};

// (C - C_prior) / sigma per axis.
struct PositionPriorCost {
  PositionPriorCost(const Eigen::Vector3d& prior, const Eigen::Vector3d& sigma)
      : prior_(prior), inv_sigma_(sigma.cwiseInverse()) {}
  template <typename T>
  bool operator()(const T* center, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (center[k] - T(prior_(k))) * T(inv_sigma_(k));
    return true;
  }
  Eigen::Vector3d prior_, inv_sigma_;
};

// Position prior with a time-correlated GNSS bias b(t), linear between two
// knots: (C - g + (1 - w) b_k + w b_k1) / sigma_white (g = truth + b + white).
struct BiasedPositionPriorCost {
  BiasedPositionPriorCost(const Eigen::Vector3d& prior, const Eigen::Vector3d& sigma, double w)
      : prior_(prior), inv_sigma_(sigma.cwiseInverse()), w_(w) {}
  template <typename T>
  bool operator()(const T* center, const T* b0, const T* b1, T* r) const {
    for (int k = 0; k < 3; ++k)
      r[k] = (center[k] - T(prior_(k)) + T(1 - w_) * b0[k] + T(w_) * b1[k]) * T(inv_sigma_(k));
    return true;
  }
  Eigen::Vector3d prior_, inv_sigma_;
  double w_;
};

// No scale in the bias: (sum_k c_k . b_k) / sigma, where c_k collects, over
// the images interpolated from knot k, weight * (fix - centroid) / (N * mean
// radius), so the residual is the mean radial bias over the mean radius.
class BiasScaleCost : public ceres::CostFunction {
 public:
  BiasScaleCost(std::vector<Eigen::Vector3d> coefficients, double sigma)
      : c_(std::move(coefficients)), inv_sigma_(1 / sigma) {
    set_num_residuals(1);
    for (size_t k = 0; k < c_.size(); ++k) mutable_parameter_block_sizes()->push_back(3);
  }
  bool Evaluate(double const* const* b, double* r, double** jac) const override {
    double sum = 0;
    for (size_t k = 0; k < c_.size(); ++k) sum += c_[k].dot(Eigen::Vector3d(b[k][0], b[k][1], b[k][2]));
    r[0] = sum * inv_sigma_;
    if (jac) {
      for (size_t k = 0; k < c_.size(); ++k)
        if (jac[k])
          for (int a = 0; a < 3; ++a) jac[k][a] = c_[k](a) * inv_sigma_;
    }
    return true;
  }

 private:
  std::vector<Eigen::Vector3d> c_;
  double inv_sigma_;
};

// First-order Gauss-Markov prior between consecutive bias knots:
// (b1 - phi b0) / (sigma sqrt(1 - phi^2)).
struct GaussMarkovCost {
  GaussMarkovCost(double phi, const Eigen::Vector3d& sigma)
      : phi_(phi), inv_sigma_(sigma.cwiseInverse() / std::sqrt(std::max(1e-12, 1 - phi * phi))) {}
  template <typename T>
  bool operator()(const T* b0, const T* b1, T* r) const {
    for (int k = 0; k < 3; ++k) r[k] = (b1[k] - T(phi_) * b0[k]) * T(inv_sigma_(k));
    return true;
  }
  double phi_;
  Eigen::Vector3d inv_sigma_;
};

// Intrinsics prior: (x - x0) / sigma for each of the 5 parameters.
struct IntrinsicsPriorCost {
  IntrinsicsPriorCost(const double* x0, const double* sigma) {
    for (int k = 0; k < kNumIntrinsics; ++k) {
      x0_[k] = x0[k];
      inv_sigma_[k] = 1.0 / sigma[k];
    }
  }
  template <typename T>
  bool operator()(const T* x, T* r) const {
    for (int k = 0; k < kNumIntrinsics; ++k) r[k] = (x[k] - T(x0_[k])) * T(inv_sigma_[k]);
    return true;
  }
  double x0_[kNumIntrinsics], inv_sigma_[kNumIntrinsics];
};

ceres::LossFunction* MakeLoss(RobustLoss loss, double scale) {
  switch (loss) {
    case RobustLoss::kTrivial: return nullptr;
    case RobustLoss::kHuber: return new ceres::HuberLoss(scale);
    case RobustLoss::kSoftL1: return new ceres::SoftLOneLoss(scale);
    case RobustLoss::kCauchy: return new ceres::CauchyLoss(scale);
  }
  return nullptr;
}

// The robust loss in pixels, weighted by 1/sigma^2.
ceres::LossFunction* ReprojectionLoss(const BundleAdjustmentOptions& o) {
  ceres::LossFunction* loss = MakeLoss(o.loss, o.loss_scale_px);
  if (o.reprojection_sigma_px == 1.0) return loss;
  return new ceres::ScaledLoss(loss, 1.0 / (o.reprojection_sigma_px * o.reprojection_sigma_px),
                               ceres::TAKE_OWNERSHIP);
}

void IntrinsicsFromCamera(const Camera& c, double* x) {
  x[0] = c.fx;
  x[1] = c.cx;
  x[2] = c.cy;
  x[3] = c.coeffs[0];
  x[4] = c.coeffs[1];
}

}  // namespace

bool BundleAdjustmentOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "bundle adjustment: " + m;
    return false;
  };
  if (!(loss_scale_px > 0)) return fail("loss_scale_px must be > 0");
  if (!(reprojection_sigma_px > 0) || !std::isfinite(reprojection_sigma_px))
    return fail("reprojection_sigma_px must be > 0");
  if (!(optical_axis_prior_sigma_deg > 0)) return fail("optical_axis_prior_sigma_deg must be > 0");
  if (!(gnss_sigma_m > 0)) return fail("gnss_sigma_m must be > 0");
  if (!gnss_min_sigma_m.allFinite() || (gnss_min_sigma_m.array() < 0).any())
    return fail("gnss_min_sigma_m must be finite and >= 0");
  if (!(gnss_loss_scale > 0)) return fail("gnss_loss_scale must be > 0");
  if (!(gnss_bias_knot_s >= 0) || !(gnss_bias_fraction >= 0 && gnss_bias_fraction < 1) ||
      !(gnss_bias_tau_s > 0) || !(gnss_bias_scale_sigma > 0))
    return fail("gnss_bias_knot_s must be >= 0, gnss_bias_fraction in [0, 1), gnss_bias_tau_s > 0, "
                "gnss_bias_scale_sigma > 0");
  if (!(gnss_sigma_v_m >= 0)) return fail("gnss_sigma_v_m must be >= 0");
  if (!(gauge_sigma_m > 0)) return fail("gauge_sigma_m must be > 0");
  if (!(relative_altitude_sigma_m > 0) || !(relative_altitude_offset_sigma_m > 0) || !(ground_up_sigma_m > 0) ||
      !(height_loss_scale > 0) || !std::isfinite(relative_altitude_sigma_m + relative_altitude_offset_sigma_m +
                                                 ground_up_sigma_m + height_loss_scale))
    return fail("relative_altitude_sigma_m, relative_altitude_offset_sigma_m, ground_up_sigma_m and "
                "height_loss_scale must be finite and > 0");
  if (ground_up_m && !std::isfinite(*ground_up_m)) return fail("ground_up_m must be finite");
  if (ground_points_per_image < 3 || !(ground_point_radius > 0 && ground_point_radius <= 1))
    return fail("ground_points_per_image must be >= 3 and ground_point_radius in (0, 1]");
  if (!(focal_prior_sigma_rel > 0) || !(principal_point_prior_sigma_rel > 0) ||
      !(distortion_prior_sigma > 0))
    return fail("intrinsics prior sigmas must be > 0");
  if (max_iterations < 1 || !(function_tolerance > 0) || solver_threads < 1)
    return fail("max_iterations and solver_threads must be >= 1, function_tolerance > 0");
  return true;
}

namespace {

ceres::Solver::Options CeresOptions(const BundleAdjustmentOptions& o) {
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::SPARSE_SCHUR;
  solver.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  solver.max_num_iterations = o.max_iterations;
  solver.function_tolerance = o.function_tolerance;
  // Flat nadir blocks slide slowly along the focal/height valley with
  // monotonic steps (each iteration gains just over function_tolerance, so
  // the last round ran to its cap); non-monotonic steps converge in 20-30.
  solver.use_nonmonotonic_steps = true;
  // Ceres sums cost and gradient per thread and the Schur eliminator
  // accumulates into shared blocks in whatever order threads finish, so
  // more than one thread changes the solution's last bits run to run
  // (docs/reliability.md).
  solver.num_threads = o.solver_threads;
  solver.minimizer_progress_to_stdout = false;
  solver.logging_type = ceres::SILENT;
  return solver;
}

}  // namespace

namespace {

// Coefficients c_k of the bias knots whose sum c_k . b_k is the mean radial
// bias of the timed fixes over their mean radius (a scale); empty when
// there are too few fixes.
std::vector<Eigen::Vector3d> BiasScaleCoefficients(const BundleAdjustmentOptions& options, const Scene& scene,
                                                   const std::vector<char>& image_used, double t_first,
                                                   size_t num_knots) {
  std::vector<int> idx;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (!image_used[i] || !im.prior.valid || !std::isfinite(im.t_s) || !im.prior.position_in_world.allFinite())
      continue;
    idx.push_back(static_cast<int>(i));
    centroid += im.prior.position_in_world;
  }
  if (idx.size() < 3) return {};
  centroid /= static_cast<double>(idx.size());
  double radius = 0;
  for (int i : idx) radius += (scene.images[i].prior.position_in_world - centroid).norm();
  radius /= static_cast<double>(idx.size());
  if (!(radius > 0)) return {};
  std::vector<Eigen::Vector3d> c(num_knots, Eigen::Vector3d::Zero());
  const double norm = 1.0 / (static_cast<double>(idx.size()) * radius * radius);
  for (int i : idx) {
    const Image& im = scene.images[i];
    const double u = (im.t_s - t_first) / options.gnss_bias_knot_s;
    const int k = std::clamp(static_cast<int>(std::floor(u)), 0, static_cast<int>(num_knots) - 2);
    const Eigen::Vector3d d = (im.prior.position_in_world - centroid) * norm;
    c[k] += (1 - (u - k)) * d;
    c[k + 1] += (u - k) * d;
  }
  return c;
}

// Holds the bias free of a scale of the fixes about their centroid.
void AddBiasScaleConstraint(const BundleAdjustmentOptions& options, std::vector<Eigen::Vector3d> c,
                            std::vector<Eigen::Vector3d>* knots, ceres::Problem* problem) {
  if (c.empty()) return;
  std::vector<double*> blocks;
  for (auto& b : *knots) blocks.push_back(b.data());
  problem->AddResidualBlock(new BiasScaleCost(std::move(c), options.gnss_bias_scale_sigma), nullptr, blocks);
}

// ", 40 range priors (RMS 0.03 m)" etc. for the log; empty without priors.
std::string HeightPriorsBrief(const BundleAdjustmentSummary& s) {
  std::string out;
  if (s.num_range_priors > 0)
    out += Str() << ", " << s.num_range_priors << " range priors (RMS " << s.range_residual_rms_m << " m)";
  if (s.num_relative_altitude_priors > 0)
    out += Str() << ", " << s.num_relative_altitude_priors << " relative altitude priors (offset "
                 << s.relative_altitude_offset_m << " m)";
  if (s.num_ground_up_priors > 0) out += Str() << ", ground height prior on " << s.num_ground_up_priors << " images";
  return out;
}

}  // namespace

double GnssWhiteFraction(const BundleAdjustmentOptions& o) {
  if (!(o.gnss_bias_knot_s > 0)) return 1.0;
  return std::sqrt(std::max(0.0, 1 - o.gnss_bias_fraction * o.gnss_bias_fraction));
}

Eigen::Vector3d GnssSigma(const BundleAdjustmentOptions& o, const GnssPrior& prior) {
  Eigen::Vector3d s;
  for (int k = 0; k < 3; ++k) {
    const double given = prior.sigma_m(k);
    const double fallback = (k == 2 && o.gnss_sigma_v_m > 0) ? o.gnss_sigma_v_m : o.gnss_sigma_m;
    s(k) = (std::isfinite(given) && given > 0) ? given : fallback;
    s(k) = std::max(s(k), o.gnss_min_sigma_m(k));
  }
  return s;
}

double ObservationErrorPx(const Scene& scene, const BaObservation& obs) {
  const Image& im = scene.images[obs.image_idx];
  const Camera& cam = scene.cameras.at(im.camera_id);
  const Eigen::Vector3d pc = im.cam_from_world * scene.points[obs.point_idx].xyz;
  if (pc.z() <= 1e-9) return std::numeric_limits<double>::infinity();
  return (cam.ImgFromCam(pc) - obs.pixel).norm();
}

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     const std::vector<BaObservation>& observations,
                                     const std::vector<char>& image_active,
                                     const std::map<int, Camera>& camera_priors,
                                     Scene* scene) {
  BundleAdjustmentSummary summary;
  std::string err;
  if (!options.Check(&err)) {
    summary.message = err;
    return summary;
  }
  Timer timer;
  const int n_images = static_cast<int>(scene->images.size());
  EVORTHO_CHECK(static_cast<int>(image_active.size()) == n_images);

  // Points with >= 2 active observations take part.
  std::vector<int> active_obs_count(scene->points.size(), 0);
  for (const auto& o : observations) {
    EVORTHO_CHECK(o.image_idx >= 0 && o.image_idx < n_images);
    EVORTHO_CHECK(o.point_idx >= 0 && o.point_idx < static_cast<int>(scene->points.size()));
    if (image_active[o.image_idx]) ++active_obs_count[o.point_idx];
  }

  // Parameter blocks.
  std::vector<std::array<double, 4>> q_cw(n_images);
  std::vector<Eigen::Vector3d> centers(n_images);
  for (int i = 0; i < n_images; ++i) {
    const Rigid3d& p = scene->images[i].cam_from_world;
    q_cw[i] = {p.rotation.w(), p.rotation.x(), p.rotation.y(), p.rotation.z()};
    centers[i] = CenterInWorld(p);
  }
  std::map<int, std::array<double, kNumIntrinsics>> intrinsics;
  for (auto& [id, cam] : scene->cameras) {
    if (cam.distortion == DistortionModel::kNone && options.refine_distortion) {
      cam.distortion = DistortionModel::kRadTan;
      cam.coeffs = {0, 0, 0, 0};
    }
    IntrinsicsFromCamera(cam, intrinsics[id].data());
  }

  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<char> image_used(n_images, 0);
  std::set<int> cameras_used;
  double initial_sq = 0;
  int num_residuals = 0;
  for (const auto& o : observations) {
    if (!image_active[o.image_idx] || active_obs_count[o.point_idx] < 2) continue;
    const Image& im = scene->images[o.image_idx];
    const Camera& cam = scene->cameras.at(im.camera_id);
    const double e = ObservationErrorPx(*scene, o);
    initial_sq += std::isfinite(e) ? e * e : 1e6;
    ++num_residuals;
    problem.AddResidualBlock(
        ReprojectionCost::Create(o.pixel, cam.distortion, cam.fy / cam.fx, cam.coeffs[2],
                                 cam.coeffs[3]),
        ReprojectionLoss(options), q_cw[o.image_idx].data(),
        centers[o.image_idx].data(), intrinsics[im.camera_id].data(),
        scene->points[o.point_idx].xyz.data());
    image_used[o.image_idx] = 1;
    cameras_used.insert(im.camera_id);
  }
  // Ground control points: their given position with its sigma, seen by
  // the active images (checkpoints stay out: they are only evaluated).
  std::vector<Eigen::Vector3d> gcp_xyz(scene->control_points.size());
  for (size_t c = 0; c < scene->control_points.size(); ++c) {
    const ControlPoint& cp = scene->control_points[c];
    if (cp.checkpoint) continue;
    gcp_xyz[c] = cp.position_in_world;
    int seen = 0;
    for (const ControlPoint::Observation& o : cp.observations) {
      if (o.image_idx < 0 || o.image_idx >= n_images || !image_used[o.image_idx]) continue;
      const Image& im = scene->images[o.image_idx];
      const Camera& cam = scene->cameras.at(im.camera_id);
      problem.AddResidualBlock(
          ReprojectionCost::Create(o.pixel, cam.distortion, cam.fy / cam.fx, cam.coeffs[2], cam.coeffs[3]),
          // Measured by hand and trusted: no robust loss, which would give up
          // exactly the GCPs that disagree most with a biased GNSS datum.
          nullptr, q_cw[o.image_idx].data(), centers[o.image_idx].data(), intrinsics[im.camera_id].data(),
          gcp_xyz[c].data());
      ++seen;
    }
    if (seen == 0) continue;
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                                 new PositionPriorCost(cp.position_in_world, cp.sigma_m)),
                             nullptr, gcp_xyz[c].data());
    ++summary.num_control_points;
  }
  summary.num_observations = num_residuals;
  if (num_residuals == 0) {
    summary.message = "no observations to adjust";
    return summary;
  }
  for (size_t p = 0; p < scene->points.size(); ++p)
    if (active_obs_count[p] >= 2) {
      ++summary.num_points;
      if (!options.refine_points) problem.SetParameterBlockConstant(scene->points[p].xyz.data());
    }

  // Pose blocks, GNSS / gauge priors.
  bool any_gnss = false;
  for (int i = 0; i < n_images; ++i)
    any_gnss |= image_used[i] && options.use_gnss_prior && scene->images[i].prior.valid;
  // GNSS bias knots over the time span of the timed, GNSS-carrying images.
  double t_first = std::numeric_limits<double>::infinity(), t_last = -t_first;
  std::vector<Eigen::Vector3d> sigmas;
  for (int i = 0; i < n_images; ++i) {
    const Image& im = scene->images[i];
    if (!image_used[i] || !im.prior.valid || !std::isfinite(im.t_s)) continue;
    t_first = std::min(t_first, im.t_s);
    t_last = std::max(t_last, im.t_s);
    sigmas.push_back(GnssSigma(options, im.prior));
  }
  std::vector<Eigen::Vector3d> bias_knots, bias_scale_c;
  Eigen::Vector3d bias_sigma = Eigen::Vector3d::Zero();
  const double white_fraction = GnssWhiteFraction(options);
  if (any_gnss && options.refine_poses && options.gnss_bias_knot_s > 0 && t_last > t_first &&
      2 * sigmas.size() > static_cast<size_t>(std::count(image_used.begin(), image_used.end(), 1))) {
    const int num_knots = static_cast<int>(std::floor((t_last - t_first) / options.gnss_bias_knot_s)) + 2;
    bias_knots.assign(num_knots, Eigen::Vector3d::Zero());
    for (int k = 0; k < 3; ++k) {
      std::vector<double> v;
      for (const auto& sg : sigmas) v.push_back(sg(k));
      bias_sigma(k) = options.gnss_bias_fraction * Median(v, 0);
    }
    // b_0 ~ N(0, sigma_b^2), then the Gauss-Markov steps.
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                                 new PositionPriorCost(Eigen::Vector3d::Zero(), bias_sigma)),
                             nullptr, bias_knots[0].data());
    bias_scale_c = BiasScaleCoefficients(options, *scene, image_used, t_first, bias_knots.size());
    // Three or more GCPs fix the scale themselves: the bias may then take up
    // a scale error of the receiver.
    if (summary.num_control_points < 3) AddBiasScaleConstraint(options, bias_scale_c, &bias_knots, &problem);
    const double phi = std::exp(-options.gnss_bias_knot_s / options.gnss_bias_tau_s);
    for (int k = 1; k < num_knots; ++k)
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<GaussMarkovCost, 3, 3, 3>(
                                   new GaussMarkovCost(phi, bias_sigma)),
                               nullptr, bias_knots[k - 1].data(), bias_knots[k].data());
  }
  for (int i = 0; i < n_images; ++i) {
    if (!image_used[i]) continue;
    ++summary.num_images;
    problem.SetManifold(q_cw[i].data(), new ceres::QuaternionManifold());
    if (!options.refine_poses) {
      problem.SetParameterBlockConstant(q_cw[i].data());
      problem.SetParameterBlockConstant(centers[i].data());
      continue;
    }
    if (const auto it = options.optical_axis_priors.find(i); it != options.optical_axis_priors.end())
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<AxisPriorCost, 3, 4>(new AxisPriorCost(
                                   it->second, options.optical_axis_prior_sigma_deg * M_PI / 180)),
                               nullptr, q_cw[i].data());
    const GnssPrior& prior = scene->images[i].prior;
    if (any_gnss) {
      if (prior.valid && prior.position_in_world.allFinite()) {
        const double t = scene->images[i].t_s;
        if (!bias_knots.empty() && std::isfinite(t)) {
          const double u = (t - t_first) / options.gnss_bias_knot_s;
          const int k = std::clamp(static_cast<int>(std::floor(u)), 0,
                                   static_cast<int>(bias_knots.size()) - 2);
          problem.AddResidualBlock(
              new ceres::AutoDiffCostFunction<BiasedPositionPriorCost, 3, 3, 3, 3>(
                  new BiasedPositionPriorCost(prior.position_in_world,
                                              white_fraction * GnssSigma(options, prior), u - k)),
              MakeLoss(options.gnss_loss, options.gnss_loss_scale), centers[i].data(),
              bias_knots[k].data(), bias_knots[k + 1].data());
        } else {
          problem.AddResidualBlock(
              new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(
                  new PositionPriorCost(prior.position_in_world, GnssSigma(options, prior))),
              MakeLoss(options.gnss_loss, options.gnss_loss_scale), centers[i].data());
        }
        ++summary.num_gnss_priors;
      }
    } else {
      problem.AddResidualBlock(
          new ceres::AutoDiffCostFunction<PositionPriorCost, 3, 3>(new PositionPriorCost(
              centers[i], Eigen::Vector3d::Constant(options.gauge_sigma_m))),
          nullptr, centers[i].data());
    }
  }

  // Camera-to-ground priors (range finder, relative altitude, ground height).
  std::vector<char> point_used(scene->points.size(), 0);
  for (size_t p = 0; p < scene->points.size(); ++p) point_used[p] = active_obs_count[p] >= 2;
  const std::vector<std::vector<int>> ground_points =
      GroundPointsUnderImages(*scene, observations, image_used, point_used, options.ground_points_per_image,
                              options.ground_point_radius);
  double relative_altitude_offset = 0;
  if (options.refine_poses) {
    const HeightPriorCounts hc =
        AddHeightPriors(options, ground_points, scene, {&q_cw, &centers, &relative_altitude_offset}, &problem);
    summary.num_range_priors = hc.range;
    summary.num_relative_altitude_priors = hc.relative_altitude;
    summary.num_ground_up_priors = hc.ground_up;
  }

  // Intrinsics: subset manifolds for what is held, priors for the rest.
  for (int id : cameras_used) {
    double* x = intrinsics[id].data();
    const Camera& cam = scene->cameras.at(id);
    const bool calibrated = options.calibrated_camera_ids.count(id) > 0;
    std::vector<int> constant;
    if (!options.refine_focal || calibrated) constant.push_back(0);
    if (!options.refine_principal_point ||
        (calibrated && !options.refine_calibrated_principal_point)) {
      constant.push_back(1);
      constant.push_back(2);
    }
    if (!options.refine_distortion || calibrated || cam.distortion == DistortionModel::kNone) {
      constant.push_back(3);
      constant.push_back(4);
    }
    if (constant.size() == kNumIntrinsics) {
      problem.SetParameterBlockConstant(x);
      continue;
    }
    if (!constant.empty()) problem.SetManifold(x, new ceres::SubsetManifold(kNumIntrinsics, constant));
    auto it = camera_priors.find(id);
    double x0[kNumIntrinsics];
    IntrinsicsFromCamera(it != camera_priors.end() ? it->second : cam, x0);
    const double sigma[kNumIntrinsics] = {
        options.focal_prior_sigma_rel * x0[0],
        options.principal_point_prior_sigma_rel * cam.width,
        options.principal_point_prior_sigma_rel * cam.width,
        options.distortion_prior_sigma, options.distortion_prior_sigma};
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<IntrinsicsPriorCost, kNumIntrinsics, kNumIntrinsics>(
            new IntrinsicsPriorCost(x0, sigma)),
        nullptr, x);
  }

  ceres::Solver::Summary ceres_summary;
  CancelOnRequest cancel;
  ceres::Solver::Options solver = CeresOptions(options);
  solver.callbacks.push_back(&cancel);
  ceres::Solve(solver, &problem, &ceres_summary);
  ThrowIfCancelled();  // aborted by the callback: the scene is left as it was
  summary.iterations = static_cast<int>(ceres_summary.iterations.size());
  summary.ceres_brief = ceres_summary.BriefReport();
  summary.success = ceres_summary.IsSolutionUsable();
  if (!summary.success) {
    summary.message = ceres_summary.message;
    return summary;
  }
  // Write back.
  for (int i = 0; i < n_images; ++i) {
    if (!image_used[i]) continue;
    const Eigen::Quaterniond q(q_cw[i][0], q_cw[i][1], q_cw[i][2], q_cw[i][3]);
    Rigid3d pose(q, Eigen::Vector3d::Zero());
    pose.translation = -(pose.rotation * centers[i]);
    scene->images[i].cam_from_world = pose;
  }
  for (int id : cameras_used) {
    Camera& cam = scene->cameras.at(id);
    const double* x = intrinsics[id].data();
    const double aspect = cam.fy / cam.fx;
    cam.fx = x[0];
    cam.fy = x[0] * aspect;
    cam.cx = x[1];
    cam.cy = x[2];
    cam.coeffs[0] = x[3];
    cam.coeffs[1] = x[4];
  }
  double final_sq = 0, finite_sq = 0;
  for (const auto& o : observations) {
    if (!image_active[o.image_idx] || active_obs_count[o.point_idx] < 2) continue;
    const double e = ObservationErrorPx(*scene, o);
    final_sq += std::isfinite(e) ? e * e : 1e6;
    if (std::isfinite(e)) finite_sq += e * e;
  }
  // A posteriori sigma of unit weight: squared residuals over the redundancy
  // (2 coordinates per observation minus 3 per point and 6 per image).
  const double redundancy =
      2.0 * num_residuals - 3.0 * summary.num_points - 6.0 * summary.num_images;
  if (redundancy > 0) summary.final_sigma_px = std::sqrt(finite_sq / redundancy);
  summary.num_gnss_bias_knots = static_cast<int>(bias_knots.size());
  if (!bias_knots.empty()) {
    double sq = 0;
    for (const auto& b : bias_knots) sq += b.squaredNorm();
    summary.gnss_bias_rms_m = std::sqrt(sq / bias_knots.size());
    for (size_t k = 0; k < bias_scale_c.size(); ++k) summary.gnss_bias_scale += bias_scale_c[k].dot(bias_knots[k]);
  }
  summary.relative_altitude_offset_m = relative_altitude_offset;
  if (summary.num_range_priors > 0) summary.range_residual_rms_m = RangeResidualRms(*scene, ground_points);
  summary.initial_rmse_px = std::sqrt(initial_sq / num_residuals);
  summary.final_rmse_px = std::sqrt(final_sq / num_residuals);
  summary.seconds = timer.ElapsedSeconds();
  summary.message = ceres_summary.message;
  LogInfo("bundle", Str() << summary.num_images << " images, " << summary.num_points
                          << " points, " << num_residuals << " observations, "
                          << summary.num_gnss_priors << " GNSS priors"
                          << (bias_knots.empty() ? std::string()
                                                 : std::string(Str() << " (bias: " << bias_knots.size()
                                                                     << " knots, RMS "
                                                                     << summary.gnss_bias_rms_m << " m)"))
                          << HeightPriorsBrief(summary) << ": RMSE "
                          << summary.initial_rmse_px << " -> " << summary.final_rmse_px
                          << " px (image sigma " << options.reprojection_sigma_px << " -> "
                          << summary.final_sigma_px << " px) in " << summary.iterations << " iterations, "
                          << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
