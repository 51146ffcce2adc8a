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
#include "sfm/bundle_problem_internal.h"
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
    return fail(
        "gnss_bias_knot_s must be >= 0, gnss_bias_fraction in [0, 1), gnss_bias_tau_s > 0, "
        "gnss_bias_scale_sigma > 0");
  if (!(gnss_sigma_v_m >= 0)) return fail("gnss_sigma_v_m must be >= 0");
  if (!(gauge_sigma_m > 0)) return fail("gauge_sigma_m must be > 0");
  if (!(relative_altitude_sigma_m > 0) || !(relative_altitude_offset_sigma_m > 0) ||
      !(ground_up_sigma_m > 0) || !(height_loss_scale > 0) ||
      !std::isfinite(relative_altitude_sigma_m + relative_altitude_offset_sigma_m +
                     ground_up_sigma_m + height_loss_scale))
    return fail(
        "relative_altitude_sigma_m, relative_altitude_offset_sigma_m, ground_up_sigma_m and "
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

// ", 40 range priors (RMS 0.03 m)" etc. for the log; empty without priors.
std::string HeightPriorsBrief(const BundleAdjustmentSummary& s) {
  std::string out;
  if (s.num_range_priors > 0)
    out += Str() << ", " << s.num_range_priors << " range priors (RMS " << s.range_residual_rms_m
                 << " m)";
  if (s.num_relative_altitude_priors > 0)
    out += Str() << ", " << s.num_relative_altitude_priors << " relative altitude priors (offset "
                 << s.relative_altitude_offset_m << " m)";
  if (s.num_ground_up_priors > 0)
    out += Str() << ", ground height prior on " << s.num_ground_up_priors << " images";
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

namespace {

// Camera-to-ground priors (range finder, relative altitude, ground height)
// on the points under each used image.
void AddCameraToGroundPriors(const BundleAdjustmentOptions& options,
                             const std::vector<BaObservation>& observations, Scene* scene,
                             BundleProblem* bp, ceres::Problem* problem,
                             BundleAdjustmentSummary* summary) {
  std::vector<char> point_used(scene->points.size(), 0);
  for (size_t p = 0; p < scene->points.size(); ++p) point_used[p] = bp->active_obs_count[p] >= 2;
  bp->ground_points =
      GroundPointsUnderImages(*scene, observations, bp->image_used, point_used,
                              options.ground_points_per_image, options.ground_point_radius);
  if (options.refine_poses) {
    const HeightPriorCounts hc =
        AddHeightPriors(options, bp->ground_points, scene,
                        {&bp->q_cw, &bp->centers, &bp->relative_altitude_offset}, problem);
    summary->num_range_priors = hc.range;
    summary->num_relative_altitude_priors = hc.relative_altitude;
    summary->num_ground_up_priors = hc.ground_up;
  }
}

// The solved blocks into the scene: poses of the used images, intrinsics of
// the used cameras.
void WriteBackBlocks(const BundleProblem& bp, Scene* scene) {
  for (size_t i = 0; i < scene->images.size(); ++i) {
    if (!bp.image_used[i]) continue;
    const auto& q_cw = bp.q_cw;
    const Eigen::Quaterniond q(q_cw[i][0], q_cw[i][1], q_cw[i][2], q_cw[i][3]);
    Rigid3d pose(q, Eigen::Vector3d::Zero());
    pose.translation = -(pose.rotation * bp.centers[i]);
    scene->images[i].cam_from_world = pose;
  }
  for (int id : bp.cameras_used) {
    Camera& cam = scene->cameras.at(id);
    const double* x = bp.intrinsics.at(id).data();
    const double aspect = cam.fy / cam.fx;
    cam.fx = x[0];
    cam.fy = x[0] * aspect;
    cam.cx = x[1];
    cam.cy = x[2];
    cam.coeffs[0] = x[3];
    cam.coeffs[1] = x[4];
  }
}

// Final errors, a posteriori sigma and the GNSS bias figures.
void SummarizeSolution(const std::vector<BaObservation>& observations,
                       const std::vector<char>& image_active, const BundleProblem& bp,
                       const Scene& scene, BundleAdjustmentSummary* s) {
  BundleAdjustmentSummary& summary = *s;
  const int num_residuals = bp.num_residuals;
  double final_sq = 0, finite_sq = 0;
  for (const auto& o : observations) {
    if (!image_active[o.image_idx] || bp.active_obs_count[o.point_idx] < 2) continue;
    const double e = ObservationErrorPx(scene, o);
    final_sq += std::isfinite(e) ? e * e : 1e6;
    if (std::isfinite(e)) finite_sq += e * e;
  }
  // A posteriori sigma of unit weight: squared residuals over the redundancy
  // (2 coordinates per observation minus 3 per point and 6 per image).
  const double redundancy =
      2.0 * num_residuals - 3.0 * summary.num_points - 6.0 * summary.num_images;
  if (redundancy > 0) summary.final_sigma_px = std::sqrt(finite_sq / redundancy);
  const auto& bias_knots = bp.bias_knots;
  summary.num_gnss_bias_knots = static_cast<int>(bias_knots.size());
  if (!bias_knots.empty()) {
    double sq = 0;
    for (const auto& b : bias_knots) sq += b.squaredNorm();
    summary.gnss_bias_rms_m = std::sqrt(sq / bias_knots.size());
    for (size_t k = 0; k < bp.bias_scale_c.size(); ++k)
      summary.gnss_bias_scale += bp.bias_scale_c[k].dot(bias_knots[k]);
  }
  summary.relative_altitude_offset_m = bp.relative_altitude_offset;
  if (summary.num_range_priors > 0)
    summary.range_residual_rms_m = RangeResidualRms(scene, bp.ground_points);
  summary.initial_rmse_px = std::sqrt(bp.initial_sq / num_residuals);
  summary.final_rmse_px = std::sqrt(final_sq / num_residuals);
}

}  // namespace

BundleAdjustmentSummary BundleAdjust(const BundleAdjustmentOptions& options,
                                     const std::vector<BaObservation>& observations,
                                     const std::vector<char>& image_active,
                                     const std::map<int, Camera>& camera_priors, Scene* scene) {
  BundleAdjustmentSummary summary;
  std::string err;
  if (!options.Check(&err)) {
    summary.message = err;
    return summary;
  }
  Timer timer;
  const int n_images = static_cast<int>(scene->images.size());
  EVORTHO_CHECK(static_cast<int>(image_active.size()) == n_images);

  // The problem, part by part (sfm/bundle_problem_internal.h).
  BundleProblem bp;
  InitBundleBlocks(options, observations, image_active, scene, &bp);
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  AddReprojectionResiduals(options, observations, image_active, scene, &bp, &problem);
  summary.num_control_points = AddControlPoints(*scene, &bp, &problem);
  const int num_residuals = bp.num_residuals;
  summary.num_observations = num_residuals;
  if (num_residuals == 0) {
    summary.message = "no observations to adjust";
    return summary;
  }
  for (size_t p = 0; p < scene->points.size(); ++p)
    if (bp.active_obs_count[p] >= 2) {
      ++summary.num_points;
      if (!options.refine_points) problem.SetParameterBlockConstant(scene->points[p].xyz.data());
    }
  AddGnssBiasKnots(options, *scene, summary.num_control_points, &bp, &problem);
  summary.num_images = static_cast<int>(std::count(bp.image_used.begin(), bp.image_used.end(), 1));
  summary.num_gnss_priors = AddPosePriors(options, *scene, &bp, &problem);
  AddCameraToGroundPriors(options, observations, scene, &bp, &problem, &summary);
  AddIntrinsics(options, camera_priors, *scene, &bp, &problem);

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
  WriteBackBlocks(bp, scene);
  SummarizeSolution(observations, image_active, bp, *scene, &summary);
  const auto& bias_knots = bp.bias_knots;
  summary.seconds = timer.ElapsedSeconds();
  summary.message = ceres_summary.message;
  LogInfo("bundle",
          Str() << summary.num_images << " images, " << summary.num_points << " points, "
                << num_residuals << " observations, " << summary.num_gnss_priors << " GNSS priors"
                << (bias_knots.empty()
                        ? std::string()
                        : std::string(Str() << " (bias: " << bias_knots.size() << " knots, RMS "
                                            << summary.gnss_bias_rms_m << " m)"))
                << HeightPriorsBrief(summary) << ": RMSE " << summary.initial_rmse_px << " -> "
                << summary.final_rmse_px << " px (image sigma " << options.reprojection_sigma_px
                << " -> " << summary.final_sigma_px << " px) in " << summary.iterations
                << " iterations, " << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
