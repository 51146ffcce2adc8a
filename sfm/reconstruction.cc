#include "sfm/reconstruction.h"

#include <omp.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <fstream>
#include <map>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/attitude.h"
#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/image_io.h"
#include "sfm/leveling.h"
#include "io/poses_csv.h"
#include "sfm/match_stage.h"
#include "sfm/model_io.h"
#include "sfm/neighbour_poses.h"
#include "sfm/register_leftovers.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

// RMS distance of points from their principal line (m).
double AcrossLineSpread(const std::vector<Eigen::Vector3d>& xs) {
  if (xs.size() < 2) return 0;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& x : xs) mean += x / xs.size();
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& x : xs) cov += (x - mean) * (x - mean).transpose() / xs.size();
  return std::sqrt(std::max(0.0, Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues()(1)));
}

// CPU time (user + system) of the process, for stage logs: on a shared
// machine wall time says little.
double ProcessCpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_utime.tv_sec + ru.ru_stime.tv_sec +
         1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

// Re-checks one track against the current poses: keeps observations within
// `threshold_px`; re-triangulates when fewer than two remain.
void RefreshTrack(const TriangulationOptions& tri_options, double threshold_px,
                  const Track& track, const Scene& scene, const std::vector<char>& active,
                  const std::vector<ImageFeatures>& features, TrackState* state) {
  std::vector<TriangulationView> views;
  std::vector<int> view_obs;
  for (size_t k = 0; k < track.size(); ++k) {
    const auto& ob = track[k];
    if (!active[ob.image_idx]) continue;
    const Image& im = scene.images[ob.image_idx];
    TriangulationView v;
    v.camera = &scene.cameras.at(im.camera_id);
    v.cam_from_world = &im.cam_from_world;
    v.pixel = features[ob.image_idx].keypoints[ob.keypoint_idx].cast<double>();
    views.push_back(v);
    view_obs.push_back(static_cast<int>(k));
  }
  state->kept.assign(track.size(), 0);
  if (views.size() < 2) {
    state->valid = false;
    return;
  }
  if (state->valid) {
    int n_kept = 0;
    std::vector<TriangulationView> kept_views;
    for (size_t v = 0; v < views.size(); ++v) {
      if (ReprojectionErrorPx(views[v], state->xyz) <= threshold_px) {
        state->kept[view_obs[v]] = 1;
        kept_views.push_back(views[v]);
        ++n_kept;
      }
    }
    if (n_kept >= 2 && MaxRayAngleDeg(kept_views, state->xyz) >= tri_options.min_angle_deg)
      return;
  }
  TriangulationOptions o = tri_options;
  o.max_error_px = threshold_px;
  std::vector<char> inlier;
  state->valid = TriangulateRobust(o, views, &state->xyz, &inlier);
  state->kept.assign(track.size(), 0);
  if (state->valid)
    for (size_t v = 0; v < views.size(); ++v) state->kept[view_obs[v]] = inlier[v];
}

}  // namespace

bool SfmOptions::Check(std::string* error) const {
  if (!features.Check(error) || !pairs.Check(error) || !matching.Check(error) ||
      !tracks.Check(error) || !init.Check(error) || !given_attitudes.Check(error) ||
      !triangulation.Check(error) ||
      (refine_rotations && !rotation_averaging.Check(error)) ||
      !bundle.Check(error) || !guided.Check(error) || !leftovers.Check(error))
    return false;
  auto fail = [&](const std::string& m) {
    if (error) *error = "sfm: " + m;
    return false;
  };
  if (round_thresholds_px.empty()) return fail("round_thresholds_px must not be empty");
  for (double t : round_thresholds_px)
    if (!(t > 0)) return fail("round thresholds must be > 0");
  if (refine_intrinsics_from_round < 0) return fail("refine_intrinsics_from_round must be >= 0");
  if (early_round_max_iterations < 1) return fail("early_round_max_iterations must be >= 1");
  if (!(early_round_function_tolerance > 0))
    return fail("early_round_function_tolerance must be > 0");
  if (min_observations_per_image < 3) return fail("min_observations_per_image must be >= 3");
  if (!(min_registered_fraction >= 0 && min_registered_fraction <= 1))
    return fail("min_registered_fraction must be in [0, 1]");
  if (!(min_reprojection_sigma_px > 0 && min_reprojection_sigma_px <= max_reprojection_sigma_px))
    return fail("need 0 < min_reprojection_sigma_px <= max_reprojection_sigma_px");
  if (!(max_focal_change > 0)) return fail("max_focal_change must be > 0");
  if (!(max_attitude_change_deg > 0 && max_attitude_change_deg <= 180))
    return fail("max_attitude_change_deg must be in (0, 180]");
  if (!(max_axis_deviation_deg >= 0 && max_axis_deviation_deg <= 180))
    return fail("max_axis_deviation_deg must be in [0, 180]");
  if (!(max_gnss_misfit_factor > 0) || !(max_gnss_misfit_offset_m >= 0))
    return fail("max_gnss_misfit_factor must be > 0 and max_gnss_misfit_offset_m >= 0");
  return true;
}

std::string SfmSummary::BriefReport() const {
  return Str() << (success ? "SfM: " : "SfM failed: ") << num_registered << " of " << num_images
               << " images registered, " << num_points << " points, " << num_observations
               << " observations, RMSE " << rmse_px << " px, focal " << focal_initial_px
               << " -> " << focal_final_px << " px, GNSS misfit " << gnss_rms_h_m << " m (h) "
               << gnss_rms_v_m << " m (v), " << seconds << " s"
               << (message.empty() ? "" : " (" + message + ")");
}

std::string SfmSummary::ToJson() const {
  nlohmann::json j;
  j["success"] = success;
  j["message"] = message;
  j["num_images"] = num_images;
  j["num_registered"] = num_registered;
  j["unregistered"] = unregistered;
  j["num_neighbour_poses"] = num_neighbour_poses;
  j["num_levelled_components"] = num_levelled_components;
  j["num_axis_outliers"] = num_axis_outliers;
  j["num_points"] = num_points;
  j["num_observations"] = num_observations;
  j["rmse_px"] = rmse_px;
  j["mean_track_length"] = mean_track_length;
  j["gnss_rms_h_m"] = gnss_rms_h_m;
  j["gnss_rms_v_m"] = gnss_rms_v_m;
  if (gnss_noise.valid)
    j["gnss_noise_from_track"] = {{"sigma_h_m", gnss_noise.sigma_h_m}, {"sigma_v_m", gnss_noise.sigma_v_m},
                                  {"fits", gnss_noise.fits}};
  if (datum.valid)
    j["datum_uncertainty"] = {{"gnss_source", datum.gnss_source},
                              {"fixes", datum.fixes},
                              {"bias_periods", datum.bias_periods},
                              {"scale_sigma_percent", 100 * datum.scale_sigma},
                              {"scale_sigma_percent_by_source",
                               {{"gnss", 100 * datum.scale_sigma_gnss},
                                {"range_finder", 100 * datum.scale_sigma_range},
                                {"relative_altitude", 100 * datum.scale_sigma_relative_altitude},
                                {"ground_height", 100 * datum.scale_sigma_ground_height}}},
                              {"ranged_images", datum.ranged_images},
                              {"horizontal_sigma_m", datum.horizontal_sigma_m},
                              {"height_sigma_m", datum.height_sigma_m},
                              {"ground_height_sigma_m", datum.ground_height_sigma_m},
                              {"edge_horizontal_sigma_m", datum.edge_horizontal_sigma_m},
                              {"horizontal_95_m", datum.horizontal_95_m},
                              {"check", DatumCheckName(datum.check)},
                              {"advice", datum.advice}};
  j["focal_initial_px"] = focal_initial_px;
  j["focal_final_px"] = focal_final_px;
  j["median_keypoints"] = features.median_keypoints;
  j["features_seconds"] = features.seconds;
  j["candidate_pairs"] = pairs.num_pairs;
  j["verified_pairs"] = matching.num_verified;
  j["median_pair_inliers"] = matching.median_inliers;
  j["matching_seconds"] = matching.seconds;
  j["num_tracks"] = tracks.num_tracks;
  j["ground_up_m"] = init.ground_up_m;
  if (given_attitudes.num_given > 0) j["given_attitudes"] = nlohmann::json::parse(given_attitudes.ToJson());
  if (rotation_averaging.success)
    j["rotation_averaging"] = {
        {"relative_rotations", rotation_averaging.relative.num_estimated},
        {"homography", rotation_averaging.relative.num_homography},
        {"essential", rotation_averaging.relative.num_essential},
        {"pairs_used", rotation_averaging.num_pairs_used},
        {"pairs_rejected", rotation_averaging.num_pairs_rejected},
        {"median_residual_before_deg", rotation_averaging.median_residual_before_deg},
        {"median_residual_after_deg", rotation_averaging.median_residual_after_deg},
        {"median_change_deg", rotation_averaging.median_change_deg},
        {"seconds", rotation_averaging.seconds}};
  j["seconds"] = seconds;
  j["peak_rss_bytes"] = peak_rss_bytes;
  nlohmann::json rounds = nlohmann::json::array();
  for (const auto& r : bundle_rounds)
    rounds.push_back({{"rmse_initial_px", r.initial_rmse_px},
                      {"rmse_final_px", r.final_rmse_px},
                      {"sigma_final_px", r.final_sigma_px},
                      {"iterations", r.iterations},
                      {"seconds", r.seconds}});
  j["bundle_rounds"] = rounds;
  j["cpu_seconds"] = cpu_seconds;
  nlohmann::json why = nlohmann::json::array();
  for (const auto& u : unregistered_images) {
    nlohmann::json tried = nlohmann::json::array();
    for (const auto& p : u.pairs)
      tried.push_back({{"partner", p.partner}, {"stage", MatchStageName(p.stage)},
                       {"outcome", PairOutcomeName(p.outcome)}, {"putative", p.num_putative},
                       {"inliers", p.num_inliers}});
    why.push_back({{"name", u.name}, {"reason", UnregisteredReasonName(u.reason)}, {"detail", u.detail},
                   {"overlap_with_registered", u.overlap_with_registered}, {"pairs", tried}});
  }
  j["unregistered_images"] = why;
  j["prior_guided_matching"] = {{"failed_pairs", prior_guided.num_failed}, {"tried", prior_guided.num_tried},
                                {"no_overlap", prior_guided.num_no_overlap}, {"no_pose", prior_guided.num_no_pose},
                                {"recovered", prior_guided.num_recovered},
                                {"inliers", prior_guided.num_inlier_matches}, {"seconds", prior_guided.seconds}};
  j["leftover_registration"] = {{"passes", leftovers.passes}, {"leftovers", leftovers.num_leftovers},
                                {"pairs_rematched", leftovers.num_pairs_rematched},
                                {"pairs_recovered", leftovers.num_pairs_recovered},
                                {"pnp_tried", leftovers.num_pnp_tried},
                                {"registered_by_pnp", leftovers.num_registered_by_pnp},
                                {"seconds", leftovers.seconds}};
  return j.dump(2);
}

SfmSummary RunSfm(const SfmOptions& options, Scene* scene) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  for (const auto& im : scene->images) {
    auto it = scene->cameras.find(im.camera_id);
    if (it == scene->cameras.end())
      throw Error(Str() << "image refers to unknown camera " << im.camera_id, im.name,
                  "camera_id");
    std::string cam_err;
    if (!it->second.IsValid(&cam_err)) throw Error("invalid camera: " + cam_err, im.name);
  }
  Timer timer;
  SfmSummary summary;
  const int n = static_cast<int>(scene->images.size());
  summary.num_images = n;
  if (!scene->cameras.empty()) summary.focal_initial_px = scene->cameras.begin()->second.fx;
  auto fail = [&](const std::string& why) {
    summary.success = false;
    summary.message = why;
    summary.seconds = timer.ElapsedSeconds();
    summary.peak_rss_bytes = PeakRssBytes();
    LogWarning(kStage, summary.BriefReport());
    return summary;
  };
  if (n < 2) return fail("fewer than two images");

  // Work on a copy: a failed SfM leaves the caller's scene untouched.
  Scene work = *scene;
  const std::map<int, Camera> camera_priors = scene->cameras;

  // 1. Features.
  std::vector<ImageFeatures> features;
  const std::string cache_dir = options.work_dir.empty() ? "" : options.work_dir + "/features";
  double cpu = ProcessCpuSeconds();
  auto cpu_step = [&](const char* stage) {
    const double now = ProcessCpuSeconds();
    LogInfo(kStage, Str() << stage << ": " << now - cpu << " s CPU");
    summary.cpu_seconds[stage] = now - cpu;
    cpu = now;
  };
  summary.features = ExtractFeatures(options.features, work, cache_dir, &features, options.read_cache);
  cpu_step("features");
  ThrowIfCancelled();

  // 2-3b. Pairs, matching, verification; lost pairs matched again near
  // where the direct poses predict. Resumed from the work folder's cache.
  MatchStageResult match_stage = MatchOrResume(options, features, *scene);
  const auto pairs = std::move(match_stage.pairs);
  auto geometries = std::move(match_stage.geometries);
  summary.pairs = match_stage.pair_summary;
  summary.matching = match_stage.matching;
  summary.prior_guided = match_stage.prior_guided;
  summary.matches_resumed = match_stage.resumed;
  RegistrationLog log;
  log.attempts = std::move(match_stage.attempts);
  cpu_step("matching");
  ThrowIfCancelled();
  if (geometries.empty()) return fail("no image pair could be verified");

  // 4. Tracks.
  std::vector<int> num_keypoints(n);
  for (int i = 0; i < n; ++i) num_keypoints[i] = static_cast<int>(features[i].size());
  auto tracks = BuildTracks(options.tracks, num_keypoints, geometries, &summary.tracks);

  // 5. Initialisation.
  std::vector<char> active;
  summary.init = InitializePoses(options.init, features, geometries, &work, &active);
  cpu_step("tracks+init");
  if (summary.init.num_initialized < 2) return fail("the layout placed fewer than two images");
  summary.given_attitudes = ApplyGivenAttitudes(options.given_attitudes, active,
                                                summary.init.used_gnss, summary.init.ground_up_m,
                                                &work);
  const std::vector<char> placed = active;

  // 5b. Rotations refined from pairwise relative rotations.
  if (options.refine_rotations) {
    summary.rotation_averaging = RefineRotations(options.rotation_averaging, features,
                                                 geometries, active, summary.init.ground_up_m,
                                                 &work);
    cpu_step("rotations");
    ThrowIfCancelled();
  }

  // 6. Rounds of re-triangulation, outlier rejection and bundle adjustment.
  std::vector<TrackState> states(tracks.size());
  BundleAdjustmentOptions ba = options.bundle;
  if (options.estimate_gnss_noise_from_track && ba.use_gnss_prior) {
    const GnssNoiseEstimate ge = EstimateGnssNoise(options.gnss_noise, work);
    if (ge.valid && 2 * ge.images_with_claimed_accuracy < ge.images_with_gnss) {
      const double f = GnssWhiteFraction(ba);
      ba.gnss_sigma_m = ge.sigma_h_m / f;
      ba.gnss_sigma_v_m = ge.sigma_v_m / f;
      summary.gnss_noise = ge;
      LogInfo(kStage, Str() << ge.BriefReport() << ": positions without accuracy get " << ba.gnss_sigma_m
                            << " m horizontal, " << ba.gnss_sigma_v_m << " m vertical");
    }
  }
  const int threads = std::max(1, omp_get_max_threads());
  std::vector<BaObservation> observations;
  std::vector<int> point_track;
  auto refresh = [&](double threshold) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (int t = 0; t < static_cast<int>(tracks.size()); ++t)
      RefreshTrack(options.triangulation, threshold, tracks[t], work, active, features,
                   &states[t]);
    // Scene points and observations from the valid tracks.
    work.points.clear();
    observations.clear();
    point_track.clear();
    for (size_t t = 0; t < tracks.size(); ++t) {
      if (!states[t].valid) continue;
      const int p = static_cast<int>(work.points.size());
      Point3D pt;
      pt.xyz = states[t].xyz;
      work.points.push_back(pt);
      point_track.push_back(static_cast<int>(t));
      for (size_t k = 0; k < tracks[t].size(); ++k)
        if (states[t].kept[k])
          observations.push_back(
              {tracks[t][k].image_idx, p,
               features[tracks[t][k].image_idx].keypoints[tracks[t][k].keypoint_idx]
                   .cast<double>()});
    }
  };
  // Connected components of the member images through tracks (kept
  // observations of valid tracks once triangulated, else all of them).
  auto components_of = [&](const std::vector<char>& member, bool triangulated) {
    std::vector<int> parent(n);
    for (int i = 0; i < n; ++i) parent[i] = i;
    std::function<int(int)> find = [&](int i) { return parent[i] == i ? i : parent[i] = find(parent[i]); };
    for (size_t t = 0; t < tracks.size(); ++t) {
      if (triangulated && !states[t].valid) continue;
      int first = -1;
      for (size_t k = 0; k < tracks[t].size(); ++k) {
        const int im = tracks[t][k].image_idx;
        if ((triangulated && !states[t].kept[k]) || !member[im]) continue;
        if (first < 0) first = im;
        else parent[find(im)] = find(first);
      }
    }
    std::map<int, std::vector<int>> components;
    for (int i = 0; i < n; ++i)
      if (member[i]) components[find(i)].push_back(i);
    std::vector<std::vector<int>> out;
    for (auto& [root, members] : components) out.push_back(std::move(members));
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
    return out;
  };
  // GNSS resolves the roll of a strip about its line to atan(sigma / spread
  // across the line): below 1 deg it is trusted.
  std::vector<double> sigmas_h;
  for (int i = 0; i < n; ++i)
    if (work.images[i].prior.valid)
      sigmas_h.push_back(GnssSigma(ba, work.images[i].prior).head<2>().norm() / std::sqrt(2.0));
  const double resolvable_spread_m = Median(sigmas_h, ba.gnss_sigma_m) / std::tan(M_PI / 180);
  auto is_free_strip = [&](const std::vector<int>& members) {
    std::vector<Eigen::Vector3d> xs;
    for (int i : members)
      if (work.images[i].prior.valid) xs.push_back(work.images[i].prior.position_in_world);
    return xs.size() >= 2 && AcrossLineSpread(xs) <= resolvable_spread_m;
  };
  {
    // Secondary strip components keep their level initial tilt under a weak
    // prior: the solver would otherwise wander along their free roll and
    // lose their points behind the cameras.
    const auto components = components_of(active, false);
    int strips = 0, strip_images = 0;
    for (size_t c = 1; c < components.size(); ++c) {
      if (components[c].size() < 2 || !is_free_strip(components[c])) continue;
      ++strips;
      for (int i : components[c]) {
        ba.optical_axis_priors[i] = OpticalAxisInWorld(work.images[i].cam_from_world);
        ++strip_images;
      }
    }
    if (strips > 0)
      LogInfo(kStage, Str() << strips << " secondary component(s) of " << strip_images
                            << " images on a line (roll free under GNSS): weak optical-axis priors ("
                            << ba.optical_axis_prior_sigma_deg << " deg)");
  }
  auto gnss_misfit = [&](Eigen::Vector3d* rms) {
    Eigen::Vector3d sq = Eigen::Vector3d::Zero();
    int count = 0;
    for (int i = 0; i < n; ++i) {
      const auto& p = work.images[i].prior;
      if (!active[i] || !p.valid || !p.position_in_world.allFinite()) continue;
      sq += (CenterInWorld(work.images[i].cam_from_world) - p.position_in_world)
                .cwiseAbs2();
      ++count;
    }
    *rms = count ? Eigen::Vector3d((sq / count).cwiseSqrt()) : Eigen::Vector3d::Zero();
    return count;
  };
  const int num_rounds = static_cast<int>(options.round_thresholds_px.size());
  std::string ba_failure;
  // Rounds `first`.. of adjustment; false when one fails (ba_failure: why).
  auto bundle_rounds = [&](int first) {
    ProgressCounter progress("bundle", num_rounds - first);
    for (int r = first; r < num_rounds; ++r) {
      ThrowIfCancelled();
      const double threshold = options.round_thresholds_px[r];
      refresh(threshold);
      // Images with too few observations sit this round out.
      std::vector<int> per_image(n, 0);
      for (const auto& o : observations) ++per_image[o.image_idx];
      std::vector<char> in_ba(n, 0);
      for (int i = 0; i < n; ++i) in_ba[i] = active[i] && per_image[i] >= 6;
      const bool intrinsics = r >= options.refine_intrinsics_from_round;
      ba.refine_focal = options.bundle.refine_focal && intrinsics;
      ba.refine_principal_point = options.bundle.refine_principal_point && intrinsics;
      ba.refine_distortion = options.bundle.refine_distortion && intrinsics;
      if (!options.refine_calibrated_intrinsics)
        ba.calibrated_camera_ids.insert(work.calibrated_camera_ids.begin(),
                                        work.calibrated_camera_ids.end());
      ba.loss_scale_px = std::max(options.bundle.loss_scale_px, threshold / 8.0);
      ba.max_iterations =
          r + 1 < num_rounds ? std::min(options.early_round_max_iterations,
                                        options.bundle.max_iterations)
                             : options.bundle.max_iterations;
      ba.function_tolerance =
          r + 1 < num_rounds ? std::max(options.early_round_function_tolerance,
                                        options.bundle.function_tolerance)
                             : options.bundle.function_tolerance;
      BundleAdjustmentSummary bs = BundleAdjust(ba, observations, in_ba, camera_priors, &work);
      if (!bs.success) {
        ba_failure = bs.message;
        return false;
      }
      summary.bundle_rounds.push_back(bs);
      for (size_t p = 0; p < work.points.size(); ++p) states[point_track[p]].xyz = work.points[p].xyz;
      if (options.estimate_reprojection_sigma && bs.final_sigma_px > 0) {
        ba.reprojection_sigma_px = std::clamp(bs.final_sigma_px, options.min_reprojection_sigma_px,
                                              options.max_reprojection_sigma_px);
        LogDebug(kStage, Str() << "round " << r + 1 << ": image coordinate sigma "
                               << ba.reprojection_sigma_px << " px for the next round");
      }
      if (options.estimate_gnss_sigma && ba.use_gnss_prior) {
        Eigen::Vector3d rms;
        if (gnss_misfit(&rms) >= 3) {
          const double h = std::sqrt(0.5 * (rms.x() * rms.x() + rms.y() * rms.y()));
          ba.gnss_min_sigma_m = options.bundle.gnss_min_sigma_m.cwiseMax(Eigen::Vector3d(h, h, rms.z()));
        }
      }
      progress.Step();
    }
    progress.Finish();
    // Final model: observations within the last threshold.
    refresh(options.round_thresholds_px.back());
    return true;
  };
  if (!bundle_rounds(0)) return fail("bundle adjustment failed: " + ba_failure);
  cpu_step("bundle");

  // 6e. Left-over images by PnP and lost pairs, guided by the model; the
  // tracks are rebuilt and the last rounds run again after each pass.
  for (int pass = 0; pass < options.leftovers.max_passes; ++pass) {
    const LeftoverInputs in{&features, &pairs, scene, &tracks, &states, options.min_observations_per_image};
    if (RegisterLeftoversPass(options.leftovers, options.guided, options.matching, in, &work,
                              &active, &geometries, &log, &summary.leftovers) == 0)
      break;
    tracks = BuildTracks(options.tracks, num_keypoints, geometries, &summary.tracks);
    states.assign(tracks.size(), TrackState());
    if (!bundle_rounds(num_rounds - std::min(num_rounds, options.leftovers.bundle_rounds)))
      return fail("bundle adjustment failed: " + ba_failure);
  }
  cpu_step("leftovers");

  // 7. Registration decision and fallbacks.
  std::vector<int> per_image(n, 0);
  for (const auto& o : observations) ++per_image[o.image_idx];
  std::vector<char> registered(n, 0);
  for (int i = 0; i < n; ++i)
    registered[i] = active[i] && per_image[i] >= options.min_observations_per_image;
  int num_registered = 0;
  // Tallies `registered` into the count and the summary's list.
  auto recount = [&]() {
    num_registered = 0;
    summary.unregistered.clear();
    for (int i = 0; i < n; ++i) {
      num_registered += registered[i];
      if (!registered[i]) summary.unregistered.push_back(work.images[i].name);
    }
    summary.num_registered = num_registered;
  };
  recount();
  if (num_registered < 2 || num_registered < options.min_registered_fraction * n)
    return fail(Str() << "only " << num_registered << " of " << n << " images registered");

  // Secondary components whose centres lie on a line: level each about its
  // line (the weak prior kept them near their initial tilt), or drop it when
  // that cannot be done. The largest is left to the pipeline's LevelToGround.
  {
    const auto components = components_of(registered, true);
    if (components.size() > 1) {
      std::map<int, int> component_of;
      for (size_t c = 0; c < components.size(); ++c)
        for (int i : components[c]) component_of[i] = static_cast<int>(c);
      std::vector<std::vector<Eigen::Vector3d*>> component_points(components.size());
      for (size_t t = 0; t < tracks.size(); ++t) {
        if (!states[t].valid) continue;
        for (size_t k = 0; k < tracks[t].size(); ++k)
          if (states[t].kept[k] && registered[tracks[t][k].image_idx]) {
            component_points[component_of[tracks[t][k].image_idx]].push_back(&states[t].xyz);
            break;
          }
      }
      for (size_t c = 1; c < components.size(); ++c) {
        const auto& members = components[c];
        std::vector<Rigid3d*> poses;
        for (int i : members) poses.push_back(&work.images[i].cam_from_world);
        const ComponentLevelingSummary cl =
            LevelComponentAboutAxis(poses, component_points[c], resolvable_spread_m, 30);
        const std::string names =
            Str() << work.images[members.front()].name << " .. " << work.images[members.back()].name;
        if (cl.applied) {
          ++summary.num_levelled_components;
          LogInfo(kStage, Str() << "component of " << members.size() << " images (" << names
                                << ", " << cl.num_points << " points, centres " << cl.across_spread_m
                                << " m across their line): rolled " << cl.rotation_deg
                                << " deg about the line to level its ground");
        } else if (cl.reason == "too few points" || cl.reason == "no ground plane") {
          for (int i : members) {
            registered[i] = 0;
            log.Decide(i, UnregisteredReason::kComponentDropped, "roll about its line free, " + cl.reason);
          }
          LogWarning(kStage, Str() << "component of " << members.size() << " images (" << names
                                   << ") dropped: its roll about its line is free and " << cl.reason);
        }
      }
      recount();
    }
  }

  // Images looking far away from where the others of their camera look
  // reproject well on a few false matches but are not registered.
  if (options.max_axis_deviation_deg > 0) {
    std::map<int, std::vector<int>> by_camera;
    for (int i = 0; i < n; ++i)
      if (registered[i]) by_camera[work.images[i].camera_id].push_back(i);
    auto axis_of = [&](int i) { return OpticalAxisInWorld(work.images[i].cam_from_world); };
    for (const auto& [camera_id, members] : by_camera) {
      if (members.size() < 5) continue;
      std::vector<double> xs, ys, zs;
      for (int i : members) {
        const Eigen::Vector3d a = axis_of(i);
        xs.push_back(a.x());
        ys.push_back(a.y());
        zs.push_back(a.z());
      }
      // The component-wise median: robust while most images are right.
      const Eigen::Vector3d median_axis =
          Eigen::Vector3d(Median(xs, 0), Median(ys, 0), Median(zs, 0)).normalized();
      for (int i : members) {
        const double deviation_deg =
            std::acos(std::clamp(axis_of(i).dot(median_axis), -1.0, 1.0)) * 180 / M_PI;
        if (deviation_deg <= options.max_axis_deviation_deg) continue;
        registered[i] = 0;
        log.Decide(i, UnregisteredReason::kAxisOutlier, Str() << deviation_deg << " deg from its camera's median axis");
        ++summary.num_axis_outliers;
        LogWarning(kStage, Str() << work.images[i].name << " unregistered: its optical axis is "
                                 << deviation_deg << " deg from the median of camera " << camera_id
                                 << " (limit " << options.max_axis_deviation_deg << " deg)");
      }
    }
    if (summary.num_axis_outliers > 0) {
      recount();
      if (num_registered < 2 || num_registered < options.min_registered_fraction * n)
        return fail(Str() << "only " << num_registered << " of " << n << " images registered after "
                          << summary.num_axis_outliers << " axis outliers");
    }
  }

  // Final points: observations in registered images only, >= 2 of them.
  std::map<int, int> id_of_idx;
  std::vector<Point3D> points;
  double sq = 0;
  int64_t n_obs = 0;
  std::vector<double> ups;
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (!states[t].valid) continue;
    Point3D pt;
    pt.xyz = states[t].xyz;
    double err_sum = 0;
    std::vector<double> errs;
    for (size_t k = 0; k < tracks[t].size(); ++k) {
      const auto& ob = tracks[t][k];
      if (!states[t].kept[k] || !registered[ob.image_idx]) continue;
      const Image& im = work.images[ob.image_idx];
      TriangulationView v{&work.cameras.at(im.camera_id), &im.cam_from_world,
                          features[ob.image_idx].keypoints[ob.keypoint_idx].cast<double>()};
      const double e = ReprojectionErrorPx(v, pt.xyz);
      errs.push_back(e);
      pt.track.push_back({im.image_id, ob.keypoint_idx});
    }
    if (pt.track.size() < 2) continue;
    for (double e : errs) {
      err_sum += e;
      sq += e * e;
    }
    n_obs += errs.size();
    pt.error_px = err_sum / errs.size();
    const auto& first = tracks[t].front();
    pt.color = features[first.image_idx].colors[first.keypoint_idx];
    ups.push_back(pt.xyz.z());
    points.push_back(std::move(pt));
  }
  summary.num_points = static_cast<int>(points.size());
  summary.num_observations = static_cast<int>(n_obs);
  summary.rmse_px = n_obs ? std::sqrt(sq / n_obs) : 0;
  summary.mean_track_length = points.empty() ? 0 : double(n_obs) / points.size();
  {
    std::vector<char> saved = active;
    active = registered;
    Eigen::Vector3d rms;
    gnss_misfit(&rms);
    summary.gnss_rms_h_m = std::sqrt(0.5 * (rms.x() * rms.x() + rms.y() * rms.y()));
    summary.gnss_rms_v_m = rms.z();
    active = saved;
  }
  {
    int claimed = 0, with_gnss = 0;
    for (int i = 0; i < n; ++i) {
      if (!registered[i] || !work.images[i].prior.valid) continue;
      ++with_gnss;
      claimed += work.images[i].prior.sigma_m.allFinite();
    }
    const std::string source = 2 * claimed >= with_gnss && with_gnss > 0 ? "claimed by the receiver"
                               : summary.gnss_noise.valid               ? "estimated from the track"
                                                                        : "default sigma";
    summary.datum = EstimateDatumUncertainty(options.datum, ba, work, registered, source);
    if (summary.datum.valid) LogInfo(kStage, summary.datum.BriefReport());
  }

  // Plausibility: a focal length far from its prior or centres far from
  // trusted GNSS mean the block folded on false matches (weak night or
  // event imagery), even at a small reprojection error.
  for (const auto& [id, cam] : work.cameras) {
    const double f0 = camera_priors.at(id).fx;
    if (std::abs(cam.fx / f0 - 1) > options.max_focal_change)
      return fail(Str() << "implausible model: focal length moved from " << f0 << " to "
                        << cam.fx << " px (more than " << 100 * options.max_focal_change
                        << " %)");
  }
  {
    std::vector<double> claimed_h;
    for (int i = 0; i < n; ++i) {
      const GnssPrior& g = work.images[i].prior;
      if (registered[i] && g.valid && std::isfinite(g.sigma_m.x()) && std::isfinite(g.sigma_m.y()))
        claimed_h.push_back(std::sqrt(0.5 * (g.sigma_m.x() * g.sigma_m.x() +
                                             g.sigma_m.y() * g.sigma_m.y())));
    }
    if (2 * claimed_h.size() > size_t(num_registered)) {
      const double limit =
          options.max_gnss_misfit_factor * Median(claimed_h, 0) + options.max_gnss_misfit_offset_m;
      if (summary.gnss_rms_h_m > limit)
        return fail(Str() << "implausible model: camera centres miss the GNSS positions by "
                          << summary.gnss_rms_h_m << " m RMS horizontally, the receiver claims "
                          << Median(claimed_h, 0) << " m (limit " << limit << " m)");
    }
  }

  {
    std::vector<double> axis_change_deg;
    for (int i = 0; i < n; ++i) {
      // Only given attitudes (IMU, gimbal) are trusted; an assumed nadir is
      // not (caliterra_small looks 38 deg off nadir).
      // Attitudes the images already contradicted were reported and set aside.
      if (!registered[i] || !active[i] || !summary.given_attitudes.trusted[i]) continue;
      const Eigen::Vector3d before = WorldFromCamRotation(*work.images[i].attitude).col(2);
      const Eigen::Vector3d after = OpticalAxisInWorld(work.images[i].cam_from_world);
      axis_change_deg.push_back(std::acos(std::clamp(before.dot(after), -1.0, 1.0)) * 180 / M_PI);
    }
    const double change = Median(axis_change_deg, 0);
    if (change > options.max_attitude_change_deg)
      return fail(Str() << "implausible model: optical axes turned by " << change
                        << " deg (median) from the given attitudes (limit "
                        << options.max_attitude_change_deg << " deg)");
  }

  // Commit to the caller's scene.
  scene->cameras = work.cameras;
  for (int i = 0; i < n; ++i) {
    if (!registered[i]) continue;
    scene->images[i].cam_from_world = work.images[i].cam_from_world;
    scene->images[i].pose_source = PoseSource::kSfm;
  }
  // Unregistered images: posed from their registered neighbour on the same
  // leg, else they keep their direct pose. Their own given attitude is kept
  // unless the images contradicted it (or given attitudes are off).
  if (options.neighbour_pose_max_gap_s > 0) {
    std::vector<char> own_attitude(n, 0);
    for (int i = 0; i < n; ++i)
      own_attitude[i] = options.given_attitudes.use && (!placed[i] || summary.given_attitudes.trusted[i]);
    summary.num_neighbour_poses = PoseUnregisteredFromNeighbours(
        work, registered, options.neighbour_pose_max_gap_s, own_attitude, scene);
  }
  scene->points = std::move(points);
  if (!ups.empty()) scene->ground_up_m = Median(ups, 0);
  summary.unregistered_images = ExplainUnregistered(
      {scene, &registered, &placed, &num_keypoints, &pairs, &log, options.min_observations_per_image,
       scene->ground_up_m.value_or(0)});
  std::vector<ImageFeatures> kept_features = features;
  if (options.drop_unregistered) {
    std::vector<Image> kept;
    std::vector<ImageFeatures> kf;
    for (int i = 0; i < n; ++i)
      if (registered[i]) {
        kept.push_back(std::move(scene->images[i]));
        kf.push_back(std::move(kept_features[i]));
      }
    scene->images = std::move(kept);
    kept_features = std::move(kf);
  } else {
    for (int i = 0; i < n; ++i)
      if (!registered[i])
        LogWarning(kStage, Str() << scene->images[i].name << " not registered; "
                                 << (scene->images[i].pose_source == PoseSource::kNeighbour
                                         ? "pose from its nearest registered neighbour"
                                         : scene->images[i].HasPose() ? "keeps its direct pose"
                                                                      : "no pose"));
  }
  if (!scene->cameras.empty()) summary.focal_final_px = scene->cameras.begin()->second.fx;
  summary.success = true;
  summary.seconds = timer.ElapsedSeconds();
  summary.peak_rss_bytes = PeakRssBytes();

  // 8. Outputs.
  if (!options.work_dir.empty()) {
    std::filesystem::create_directories(options.work_dir);
    WriteColmapText(*scene, &kept_features, options.work_dir + "/sparse");
    WritePly(*scene, options.work_dir + "/sparse.ply");
    if (scene->site.valid()) WritePosesCsv(*scene, options.work_dir + "/poses.csv");
    const std::string json_path = options.work_dir + "/sfm_summary.json";
    WriteTextFileAtomic(json_path, summary.ToJson() + "\n");
  }
  LogInfo(kStage, summary.BriefReport());
  return summary;
}

}  // namespace evortho
