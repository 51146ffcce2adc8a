#include "sfm/reconstruction.h"

#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <map>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "sfm/adjust_in_rounds.h"
#include "sfm/axis_outliers.h"
#include "sfm/decide_registration.h"
#include "sfm/direct_from_matches.h"
#include "sfm/level_components.h"
#include "sfm/match_stage.h"
#include "sfm/model_points.h"
#include "sfm/neighbour_poses.h"
#include "sfm/plausibility.h"
#include "sfm/register_leftovers.h"
#include "sfm/round_options.h"
#include "sfm/sfm_outputs.h"
#include "sfm/strip_priors.h"
#include "sfm/track_components.h"
#include "sfm/triangulate_tracks.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

// CPU time (user + system) of the process, for stage logs: on a shared
// machine wall time says little.
double ProcessCpuSeconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_utime.tv_sec + ru.ru_stime.tv_sec +
         1e-6 * (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

SfmFailure FailureOf(PlausibilityOutcome outcome) {
  switch (outcome) {
    case PlausibilityOutcome::kPlausible:
      return SfmFailure::kNone;
    case PlausibilityOutcome::kFocalMoved:
      return SfmFailure::kImplausibleFocal;
    case PlausibilityOutcome::kGnssMisfit:
      return SfmFailure::kImplausibleGnssMisfit;
    case PlausibilityOutcome::kAttitudeTurned:
      return SfmFailure::kImplausibleAttitude;
  }
  return SfmFailure::kNone;
}

// The stages of RunSfm in order (reconstruction.h), on a copy of the
// caller's scene that is committed only when SfM succeeds. Each step
// returns false when SfM failed there (the summary says why).
class SfmRun {
 public:
  SfmRun(const SfmOptions& options, Scene* scene)
      : options_(options), scene_(scene), n_(static_cast<int>(scene->images.size())) {}

  SfmSummary Run() {
    summary_.num_images = n_;
    if (!scene_->cameras.empty()) summary_.focal_initial_px = scene_->cameras.begin()->second.fx;
    if (n_ < 2) {
      Fail(SfmFailure::kTooFewImages, "fewer than two images");
      return summary_;
    }
    // Work on a copy: a failed SfM leaves the caller's scene untouched.
    work_ = *scene_;
    camera_priors_ = scene_->cameras;
    if (MatchImages() && PlaceImages() && Adjust() && Register()) {
      Measure();
      if (CheckModel()) {
        Commit();
        WriteOutputs();
      }
    }
    return summary_;
  }

 private:
  bool Fail(SfmFailure failure, const std::string& why) {
    summary_.success = false;
    summary_.failure = failure;
    summary_.message = why;
    summary_.seconds = timer_.ElapsedSeconds();
    summary_.peak_rss_bytes = PeakRssBytes();
    LogWarning(kStage, summary_.BriefReport());
    return false;
  }

  void CpuStep(const char* stage) {
    const double now = ProcessCpuSeconds();
    LogInfo(kStage, Str() << stage << ": " << now - cpu_ << " s CPU, RSS "
                          << CurrentRssBytes() / (1 << 20) << " MB (peak "
                          << PeakRssBytes() / (1 << 20) << " MB)");
    summary_.cpu_seconds[stage] = now - cpu_;
    cpu_ = now;
  }

  void Recount() {
    num_registered_ = CountRegistered(work_, registered_, &summary_.unregistered);
    summary_.num_registered = num_registered_;
  }

  // 1-4. Features, pairs, matching (with the lost pairs matched again near
  // where the direct poses predict; resumed from the work folder's cache),
  // tracks.
  bool MatchImages() {
    const std::string cache_dir = options_.work_dir.empty() ? "" : options_.work_dir + "/features";
    cpu_ = ProcessCpuSeconds();
    summary_.features =
        ExtractFeatures(options_.features, work_, cache_dir, &features_, options_.read_cache);
    CpuStep("features");
    ThrowIfCancelled();
    UnguidedHook pose_direct;
    if (options_.direct_from_matches)
      pose_direct = [this](const std::vector<TwoViewGeometry>& unguided) { PoseDirect(unguided); };
    MatchStageResult match_stage = MatchOrResume(options_, features_, *scene_, pose_direct);
    pairs_ = std::move(match_stage.pairs);
    geometries_ = std::move(match_stage.geometries);
    summary_.pairs = match_stage.pair_summary;
    summary_.matching = match_stage.matching;
    summary_.prior_guided = match_stage.prior_guided;
    summary_.matches_resumed = match_stage.resumed;
    log_.attempts = std::move(match_stage.attempts);
    CpuStep("matching");
    ThrowIfCancelled();
    if (geometries_.empty())
      return Fail(SfmFailure::kNoVerifiedPair, "no image pair could be verified");
    num_keypoints_.resize(n_);
    for (int i = 0; i < n_; ++i) num_keypoints_[i] = static_cast<int>(features_[i].size());
    model_.tracks = BuildTracks(options_.tracks, num_keypoints_, geometries_, &summary_.tracks);
    return true;
  }

  // 3a. Direct poses from the verified time-neighbour pairs, on the caller's
  // scene (a failed SfM leaves them: the poses of the images it leaves out)
  // and on the working copy, which was taken from it. Its CPU time is not
  // matching's.
  void PoseDirect(const std::vector<TwoViewGeometry>& unguided) {
    const double cpu_before = ProcessCpuSeconds();
    const std::vector<DirectPairMotion> motions =
        PairMotionsFromMatches(options_.direct, *scene_, features_, unguided);
    summary_.direct = DirectGeoreference(options_.direct, scene_, &motions);
    summary_.direct_ran = true;
    for (int i = 0; i < n_; ++i) {
      work_.images[i].cam_from_world = scene_->images[i].cam_from_world;
      work_.images[i].pose_source = scene_->images[i].pose_source;
    }
    work_.ground_up_m = scene_->ground_up_m;
    const double used = ProcessCpuSeconds() - cpu_before;
    summary_.cpu_seconds["direct"] = used;
    cpu_ += used;
    LogInfo(kStage, Str() << "direct poses from " << motions.size()
                          << " matched frame pairs: " << used << " s CPU");
  }

  // 5-5b. GNSS-seeded layout, given attitudes, rotation averaging.
  bool PlaceImages() {
    summary_.init = InitializePoses(options_.init, features_, geometries_, &work_, &active_);
    CpuStep("tracks+init");
    if (summary_.init.num_initialized < 2)
      return Fail(SfmFailure::kLayoutTooSmall, "the layout placed fewer than two images");
    summary_.given_attitudes =
        ApplyGivenAttitudes(options_.given_attitudes, active_, summary_.init.used_gnss,
                            summary_.init.ground_up_m, &work_);
    placed_ = active_;
    if (options_.refine_rotations) {
      summary_.rotation_averaging =
          RefineRotations(options_.rotation_averaging, features_, geometries_, active_,
                          summary_.init.ground_up_m, &work_);
      CpuStep("rotations");
      ThrowIfCancelled();
    }
    return true;
  }

  // 6. Rounds of re-triangulation, outlier rejection and bundle adjustment;
  // 6e. left-over images by PnP and lost pairs, guided by the model: the
  // tracks are rebuilt and the last rounds run again after each pass.
  bool Adjust() {
    model_.states.assign(model_.tracks.size(), TrackState());
    ba_ = options_.bundle;
    summary_.gnss_noise = WeighGnssFromTrack(options_, work_, &ba_);
    resolvable_spread_m_ = ResolvableSpreadM(ba_, work_);
    AddStripAxisPriors(TrackComponents(model_, n_, active_, false), work_, resolvable_spread_m_,
                       &ba_);
    const int num_rounds = static_cast<int>(options_.round_thresholds_px.size());
    const RoundInputs in{&features_, &camera_priors_, &active_};
    RoundsResult rounds =
        AdjustInRounds(options_, 0, in, &work_, &model_, &ba_, &summary_.bundle_rounds);
    if (rounds.outcome != RoundsOutcome::kAdjusted)
      return Fail(SfmFailure::kBundleFailed, "bundle adjustment failed: " + rounds.message);
    CpuStep("bundle");
    for (int pass = 0; pass < options_.leftovers.max_passes; ++pass) {
      const LeftoverInputs lin{&features_,     &pairs_,        scene_,
                               &model_.tracks, &model_.states, options_.min_observations_per_image};
      const int posed_before = summary_.leftovers.num_registered_by_pnp;
      if (RegisterLeftoversPass(options_.leftovers, options_.guided, options_.matching, lin, &work_,
                                &active_, &geometries_, &log_, &summary_.leftovers) == 0)
        break;
      const int pass_rounds = summary_.leftovers.num_registered_by_pnp > posed_before
                                  ? options_.leftovers.bundle_rounds
                                  : options_.leftovers.bundle_rounds_pairs_only;
      model_.tracks = BuildTracks(options_.tracks, num_keypoints_, geometries_, &summary_.tracks);
      model_.states.assign(model_.tracks.size(), TrackState());
      rounds = AdjustInRounds(options_, num_rounds - std::min(num_rounds, pass_rounds), in, &work_,
                              &model_, &ba_, &summary_.bundle_rounds);
      if (rounds.outcome != RoundsOutcome::kAdjusted)
        return Fail(SfmFailure::kBundleFailed, "bundle adjustment failed: " + rounds.message);
    }
    CpuStep("leftovers");
    return true;
  }

  // 7. Registration decision; secondary components on a line levelled or
  // dropped; optical-axis outliers unregistered.
  bool Register() {
    registered_ =
        DecideRegistration(options_.min_observations_per_image, model_.observations, active_);
    Recount();
    if (!EnoughRegistered(num_registered_, n_, options_.min_registered_fraction))
      return Fail(SfmFailure::kTooFewRegistered,
                  Str() << "only " << num_registered_ << " of " << n_ << " images registered");
    const auto components = TrackComponents(model_, n_, registered_, true);
    if (components.size() > 1) {
      summary_.num_levelled_components =
          LevelComponents(components, resolvable_spread_m_, &model_, &work_, &registered_, &log_)
              .num_levelled;
      Recount();
    }
    if (options_.max_axis_deviation_deg > 0) {
      summary_.num_axis_outliers =
          RejectAxisOutliers(options_.max_axis_deviation_deg, work_, &registered_, &log_);
      if (summary_.num_axis_outliers > 0) {
        Recount();
        if (!EnoughRegistered(num_registered_, n_, options_.min_registered_fraction))
          return Fail(SfmFailure::kTooFewRegistered, Str() << "only " << num_registered_ << " of "
                                                           << n_ << " images registered after "
                                                           << summary_.num_axis_outliers
                                                           << " axis outliers");
      }
    }
    return true;
  }

  // Final points (observations in registered images only, >= 2 of them),
  // centres against GNSS, datum uncertainty.
  void Measure() {
    ModelPoints mp = CollectModelPoints(model_, features_, work_, registered_);
    summary_.num_points = static_cast<int>(mp.points.size());
    summary_.num_observations = static_cast<int>(mp.num_observations);
    summary_.rmse_px = mp.rmse_px;
    summary_.mean_track_length = mp.mean_track_length;
    points_ = std::move(mp.points);
    heights_up_m_ = std::move(mp.heights_up_m);
    Eigen::Vector3d rms;
    GnssMisfitRms(work_, registered_, &rms);
    summary_.gnss_rms_h_m = std::sqrt(0.5 * (rms.x() * rms.x() + rms.y() * rms.y()));
    summary_.gnss_rms_v_m = rms.z();
    int claimed = 0, with_gnss = 0;
    for (int i = 0; i < n_; ++i) {
      if (!registered_[i] || !work_.images[i].prior.valid) continue;
      ++with_gnss;
      claimed += work_.images[i].prior.sigma_m.allFinite();
    }
    const std::string source = 2 * claimed >= with_gnss && with_gnss > 0 ? "claimed by the receiver"
                               : summary_.gnss_noise.valid ? "estimated from the track"
                                                           : "default sigma";
    summary_.datum = EstimateDatumUncertainty(options_.datum, ba_, work_, registered_, source);
    if (summary_.datum.valid) LogInfo(kStage, summary_.datum.BriefReport());
  }

  bool CheckModel() {
    const PlausibilityCheck check =
        CheckPlausibility(options_, {&work_, &camera_priors_, &registered_, &active_,
                                     &summary_.given_attitudes.trusted, summary_.gnss_rms_h_m});
    if (check.outcome == PlausibilityOutcome::kPlausible) return true;
    return Fail(FailureOf(check.outcome), check.message);
  }

  // Commit to the caller's scene. Unregistered images: posed from their
  // registered neighbour on the same leg, else they keep their direct pose;
  // explained, then dropped or kept.
  void Commit() {
    scene_->cameras = work_.cameras;
    for (int i = 0; i < n_; ++i) {
      if (!registered_[i]) continue;
      scene_->images[i].cam_from_world = work_.images[i].cam_from_world;
      scene_->images[i].pose_source = PoseSource::kSfm;
    }
    summary_.num_neighbour_poses =
        PoseFromNeighbours(options_.neighbour_pose_max_gap_s, options_.given_attitudes.use, work_,
                           registered_, placed_, summary_.given_attitudes.trusted, scene_);
    scene_->points = std::move(points_);
    if (!heights_up_m_.empty()) scene_->ground_up_m = Median(heights_up_m_, 0);
    summary_.unregistered_images =
        ExplainUnregistered({scene_, &registered_, &placed_, &num_keypoints_, &pairs_, &log_,
                             options_.min_observations_per_image, scene_->ground_up_m.value_or(0)});
    kept_features_ = std::move(features_);
    if (options_.drop_unregistered) {
      std::vector<Image> kept;
      std::vector<ImageFeatures> kf;
      for (int i = 0; i < n_; ++i)
        if (registered_[i]) {
          kept.push_back(std::move(scene_->images[i]));
          kf.push_back(std::move(kept_features_[i]));
        }
      scene_->images = std::move(kept);
      kept_features_ = std::move(kf);
    } else {
      for (int i = 0; i < n_; ++i)
        if (!registered_[i])
          LogWarning(kStage, Str() << scene_->images[i].name << " not registered; "
                                   << (scene_->images[i].pose_source == PoseSource::kNeighbour
                                           ? "pose from its nearest registered neighbour"
                                       : scene_->images[i].HasPose() ? "keeps its direct pose"
                                                                     : "no pose"));
    }
    if (!scene_->cameras.empty()) summary_.focal_final_px = scene_->cameras.begin()->second.fx;
    summary_.success = true;
    summary_.seconds = timer_.ElapsedSeconds();
    summary_.peak_rss_bytes = PeakRssBytes();
  }

  // 8. Outputs.
  void WriteOutputs() {
    if (!options_.work_dir.empty())
      WriteSfmOutputs(options_.work_dir, *scene_, kept_features_, summary_.ToJson());
    LogInfo(kStage, summary_.BriefReport());
  }

  const SfmOptions& options_;
  Scene* scene_;  // the caller's
  const int n_;
  Timer timer_;
  double cpu_ = 0;
  SfmSummary summary_;
  Scene work_;
  std::map<int, Camera> camera_priors_;  // cameras before SfM
  std::vector<ImageFeatures> features_, kept_features_;
  std::vector<std::pair<int, int>> pairs_;  // candidate pairs
  std::vector<TwoViewGeometry> geometries_;
  RegistrationLog log_;
  std::vector<int> num_keypoints_;
  TrackModel model_;
  std::vector<char> active_;      // in the model
  std::vector<char> placed_;      // placed by the layout
  std::vector<char> registered_;  // in the final model
  int num_registered_ = 0;
  BundleAdjustmentOptions ba_;  // the last round's
  double resolvable_spread_m_ = 0;
  std::vector<Point3D> points_;
  std::vector<double> heights_up_m_;
};

}  // namespace

bool SfmOptions::Check(std::string* error) const {
  if (!features.Check(error) || !pairs.Check(error) || !matching.Check(error) ||
      !tracks.Check(error) || !init.Check(error) || !given_attitudes.Check(error) ||
      !triangulation.Check(error) || (refine_rotations && !rotation_averaging.Check(error)) ||
      !bundle.Check(error) || !guided.Check(error) || !leftovers.Check(error) ||
      (direct_from_matches && !direct.Check(error)))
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
               << " observations, RMSE " << rmse_px << " px, focal " << focal_initial_px << " -> "
               << focal_final_px << " px, GNSS misfit " << gnss_rms_h_m << " m (h) " << gnss_rms_v_m
               << " m (v), " << seconds << " s" << (message.empty() ? "" : " (" + message + ")");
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
    j["gnss_noise_from_track"] = {{"sigma_h_m", gnss_noise.sigma_h_m},
                                  {"sigma_v_m", gnss_noise.sigma_v_m},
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
  if (given_attitudes.num_given > 0)
    j["given_attitudes"] = nlohmann::json::parse(given_attitudes.ToJson());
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
      tried.push_back({{"partner", p.partner},
                       {"stage", MatchStageName(p.stage)},
                       {"outcome", PairOutcomeName(p.outcome)},
                       {"putative", p.num_putative},
                       {"inliers", p.num_inliers}});
    why.push_back({{"name", u.name},
                   {"reason", UnregisteredReasonName(u.reason)},
                   {"detail", u.detail},
                   {"overlap_with_registered", u.overlap_with_registered},
                   {"pairs", tried}});
  }
  j["unregistered_images"] = why;
  j["prior_guided_matching"] = {{"failed_pairs", prior_guided.num_failed},
                                {"tried", prior_guided.num_tried},
                                {"no_overlap", prior_guided.num_no_overlap},
                                {"no_pose", prior_guided.num_no_pose},
                                {"recovered", prior_guided.num_recovered},
                                {"inliers", prior_guided.num_inlier_matches},
                                {"seconds", prior_guided.seconds}};
  j["leftover_registration"] = {{"passes", leftovers.passes},
                                {"leftovers", leftovers.num_leftovers},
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
      throw Error(Str() << "image refers to unknown camera " << im.camera_id, im.name, "camera_id");
    std::string cam_err;
    if (!it->second.IsValid(&cam_err)) throw Error("invalid camera: " + cam_err, im.name);
  }
  return SfmRun(options, scene).Run();
}

}  // namespace evortho
