#include "pipeline/build.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <optional>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/poses_csv.h"
#include "pipeline/report.h"
#include "pipeline/sfm_result_cache.h"
#include "sfm/reconstruction.h"
#include "sfm/stage_keys.h"

namespace evortho {
namespace {
constexpr const char* kStage = "build";

SfmReport ToReport(const SfmSummary& s) {
  SfmReport r;
  r.ran = true;
  r.success = s.success;
  r.message = s.message;
  r.num_images = s.num_images;
  r.num_registered = s.num_registered;
  r.unregistered = s.unregistered;
  r.unregistered_images = s.unregistered_images;
  r.num_neighbour_poses = s.num_neighbour_poses;
  r.num_axis_outliers = s.num_axis_outliers;
  r.num_points = s.num_points;
  r.median_keypoints = s.features.median_keypoints;
  r.median_matches = s.matching.median_inliers;
  r.num_verified_pairs = s.matching.num_verified;
  r.num_pairs_recovered_by_priors = s.prior_guided.num_recovered;
  r.num_pairs_tried_by_priors = s.prior_guided.num_tried;
  r.num_pairs_recovered_by_model = s.leftovers.num_pairs_recovered;
  r.num_pairs_tried_by_model = s.leftovers.num_pairs_rematched;
  r.num_registered_by_pnp = s.leftovers.num_registered_by_pnp;
  r.rmse_px = s.rmse_px;
  r.mean_track_length = s.mean_track_length;
  r.gnss_rms_h_m = s.gnss_rms_h_m;
  r.gnss_rms_v_m = s.gnss_rms_v_m;
  r.focal_initial_px = s.focal_initial_px;
  r.focal_final_px = s.focal_final_px;
  r.datum_valid = s.datum.valid;
  r.scale_sigma_percent = 100 * s.datum.scale_sigma;
  r.horizontal_sigma_m = s.datum.horizontal_sigma_m;
  r.height_sigma_m = s.datum.height_sigma_m;
  r.ground_height_sigma_m = s.datum.ground_height_sigma_m;
  r.horizontal_95_m = s.datum.horizontal_95_m;
  r.datum_source = s.datum.gnss_source;
  r.scale_sources = s.datum.ScaleSourcesBrief();
  r.datum_advice = s.datum.advice;
  if (s.given_attitudes.num_given > 0) r.given_attitudes = s.given_attitudes.BriefReport();
  for (const GivenAttitudeCheck& c : s.given_attitudes.contradicted)
    r.attitude_contradictions.push_back(
        Str() << c.name << ": " << GivenAttitudeOutcomeName(c.outcome)
              << (c.outcome == GivenAttitudeOutcome::kTiltContradicted
                      ? std::string(Str() << " (optical axis " << c.tilt_from_nadir_deg
                                          << " deg from nadir)")
                      : std::string(Str() << " (" << c.heading_difference_deg
                                          << " deg off the images' heading)")));
  r.seconds = s.seconds;
  r.json = s.ToJson();
  return r;
}

// SfM, or its result from the work folder's cache (sfm_result_cache.h)
// when an earlier run with the same scene and options wrote it; fills
// summary->sfm and summary->resumed. An error inside SfM is a failed SfM.
void RunOrResumeSfm(const SfmOptions& options, Scene* scene, BuildSummary* summary) {
  const std::string path = options.work_dir + "/sfm/result.bin";
  const uint64_t key = SfmResultKey(options, *scene);
  ResumeSummary& resumed = summary->resumed;
  if (options.read_cache) {
    std::string why;
    std::optional<DirectGeorefSummary> direct;
    const CacheReadOutcome outcome =
        ReadSfmResultCache(path, key, &summary->sfm, scene, &why, &direct);
    if (outcome == CacheReadOutcome::kOk) {
      if (direct) {
        summary->direct = std::move(*direct);
        summary->direct_in_sfm = true;
      }
      resumed.sfm = true;
      resumed.sfm_cache_path = path;
      resumed.features_cached = resumed.features_total = summary->sfm.num_images;
      resumed.matches = true;
      resumed.num_verified_pairs = summary->sfm.num_verified_pairs;
      resumed.saved_seconds = summary->sfm.seconds;
      LogInfo("sfm", Str() << "resumed from " << path << ": " << summary->sfm.num_registered
                           << " of " << summary->sfm.num_images << " images registered, "
                           << summary->sfm.num_points << " points (saved " << resumed.saved_seconds
                           << " s)");
      return;
    }
    if (outcome == CacheReadOutcome::kCorrupt)
      LogWarning("sfm", Str() << "ignoring the SfM cache " << path << " (" << why
                              << "): running SfM again");
    else if (outcome == CacheReadOutcome::kStale)
      LogInfo("sfm", Str() << "SfM cache " << path << " is for " << why << ": running SfM again");
  }
  const Scene before = *scene;
  SfmSummary ss;
  bool completed = false;
  try {
    ss = RunSfm(options, scene);
    completed = true;
  } catch (const Cancelled&) {
    throw;
  } catch (const Error& e) {
    ss.success = false;
    ss.message = e.what();
  }
  summary->sfm = ToReport(ss);
  if (ss.direct_ran) {
    summary->direct = ss.direct;
    summary->direct_in_sfm = true;
  }
  resumed.features_cached = ss.features.num_cached;
  resumed.features_total = ss.features.num_images;
  resumed.matches = ss.matches_resumed;
  resumed.num_verified_pairs = ss.matching.num_verified;
  if (ss.matches_resumed) resumed.saved_seconds += ss.matching.seconds + ss.prior_guided.seconds;
  if (!completed) return;
  try {
    WriteSfmResultCache(path, key, summary->sfm, before, *scene,
                        ss.direct_ran ? &ss.direct : nullptr);
  } catch (const Error& e) {
    LogWarning("sfm", Str() << "SfM cache not written: " << e.what());
  }
}

void Stage(BuildSummary* s, const std::string& name, const Timer& t) {
  s->timings.push_back({name, t.ElapsedSeconds(), PeakRssBytes()});
  ThrowIfCancelled();
}

}  // namespace

std::string ResumeSummary::BriefReport() const {
  if (!any()) return "nothing resumed";
  Str s;
  s << "resumed: features " << features_cached << "/" << features_total;
  if (matches) s << ", matches " << num_verified_pairs << " pairs";
  if (sfm) s << ", SfM from " << sfm_cache_path;
  if (saved_seconds > 0) s << " (saved " << saved_seconds << " s)";
  return s;
}

bool BuildOptions::Check(std::string* error) const {
  if (!direct.Check(error)) return false;
  if (!ortho.Check(error)) return false;
  if (!selection.Check(error)) return false;
  if (!sfm.Check(error)) return false;
  if (!(ground_alt_sigma_m > 0) || !std::isfinite(ground_alt_sigma_m) ||
      !(flight_height_sigma_m > 0) || !std::isfinite(flight_height_sigma_m)) {
    *error = "ground altitude and flight height sigmas must be finite and > 0";
    return false;
  }
  if (flight_height_m && !(std::isfinite(*flight_height_m) && *flight_height_m > 0)) {
    *error = "flight height must be a positive number of metres";
    return false;
  }
  if (flight_height_m && direct.ground_alt_m) {
    *error = "give either a ground altitude or a flight height, not both";
    return false;
  }
  return true;
}

namespace {

// The ground height the user gave (--ground-alt or --flight-height), in the
// world frame, with its sigma; nullopt when neither was given.
struct GivenGround {
  double up_m = 0;
  double sigma_m = 0;
  std::string source;
};
std::optional<GivenGround> GroundFromOptions(const BuildOptions& options, const Scene& scene) {
  if (options.direct.ground_alt_m) {
    // ENU up at the site centre equals altitude minus the origin altitude.
    return GivenGround{*options.direct.ground_alt_m - scene.site.origin().alt_m,
                       options.ground_alt_sigma_m, "--ground-alt"};
  }
  if (!options.flight_height_m) return std::nullopt;
  std::vector<double> up;
  for (const Image& im : scene.images)
    if (im.prior.valid) up.push_back(im.prior.position_in_world.z());
  if (up.empty()) throw Error("--flight-height needs GNSS positions", "", "--flight-height");
  return GivenGround{Median(up, 0) - *options.flight_height_m, options.flight_height_sigma_m,
                     "--flight-height"};
}

}  // namespace

namespace {

// Direct georeferencing as the build runs it (a --flight-height becomes
// its ground altitude).
DirectGeorefOptions DirectOptions(const BuildOptions& options, const Scene& scene) {
  DirectGeorefOptions direct = options.direct;
  if (const auto g = GroundFromOptions(options, scene); g && options.flight_height_m)
    direct.ground_alt_m = g->up_m + scene.site.origin().alt_m;
  return direct;
}

void RunDirect(const BuildOptions& options, const std::string& stage, Scene* scene,
               BuildSummary* summary) {
  Timer t;
  summary->direct = DirectGeoreference(DirectOptions(options, *scene), scene);
  summary->direct_in_sfm = false;
  Stage(summary, stage, t);
}

// Given poses (--poses) over the direct ones.
void ReadGivenPoses(const BuildOptions& options, Scene* scene_ptr, BuildSummary* summary) {
  Scene& scene = *scene_ptr;
  Timer t;
  ReadPosesOptions ro;
  ro.sensor = options.poses_sensor;
  const ReadPosesSummary rs = ReadPoses(ro, options.poses_path, &scene);
  if (rs.num_matched == 0)
    throw Error("no image matches a pose (by file name or time)", options.poses_path);
  if (!rs.unmatched.empty())
    LogWarning(kStage, Str() << rs.unmatched.size() << " images have no pose in "
                             << options.poses_path << " and keep direct poses");
  // A ground height from image motion used the GNSS baselines and heights;
  // measure it again on the given poses' centres (consumer GNSS biased it
  // by metres, which misregisters a mosaic from true poses).
  if (summary->direct.ground_source == GroundSource::kImageMotion) {
    Scene probe = scene;
    for (Image& im : probe.images) {
      if (im.pose_source != PoseSource::kGiven) continue;
      im.prior.valid = true;
      im.prior.position_in_world = CenterInWorld(im.cam_from_world);
      im.prior.relative_altitude_m.reset();
    }
    const DirectGeorefSummary ds = DirectGeoreference(options.direct, &probe);
    if (ds.ground_source == GroundSource::kImageMotion && probe.ground_up_m) {
      LogInfo(kStage,
              Str() << "ground from image motion over the given poses: " << *probe.ground_up_m
                    << " m (over GNSS: " << *scene.ground_up_m << " m)");
      scene.ground_up_m = probe.ground_up_m;
    }
  }
  summary->mode_used = "given poses";
  summary->images_registered = rs.num_matched;
  LogInfo(kStage, Str() << rs.num_matched << " of " << scene.images.size() << " images posed from "
                        << options.poses_path);
  Stage(summary, "given poses", t);
}

// Structure from motion; it poses the scene by direct georeferencing from
// its own matches (SfmOptions::direct_from_matches) instead of a separate
// direct pass. A failed SfM falls back to the direct pass on the scene as
// it was. True when the poses come from SfM.
bool RunSfmStage(const BuildOptions& options, const std::string& work_dir, Scene* scene_ptr,
                 BuildSummary* summary) {
  Scene& scene = *scene_ptr;
  Timer t;
  SfmOptions so = options.sfm;
  so.direct_from_matches = true;
  so.direct = DirectOptions(options, scene);
  if (const auto g = GroundFromOptions(options, scene)) {
    so.bundle.ground_up_m = g->up_m;
    so.bundle.ground_up_sigma_m = g->sigma_m;
    LogInfo(kStage, Str() << "ground height prior from " << g->source << ": " << g->up_m << " +- "
                          << g->sigma_m << " m in the site frame");
  }
  if (so.work_dir.empty()) so.work_dir = work_dir;
  std::filesystem::create_directories(so.work_dir);
  if (!options.gcp_path.empty())
    AddControlPoints(options.control_points, ReadGcpFile(options.gcp_path), false, &scene);
  if (!options.checkpoints_path.empty())
    AddControlPoints(options.control_points, ReadGcpFile(options.checkpoints_path), true, &scene);
  Scene backup = scene;
  so.read_cache = options.read_cache;
  RunOrResumeSfm(so, &scene, summary);
  if (summary->resumed.any()) LogInfo(kStage, summary->resumed.BriefReport());
  const SfmReport& ss = summary->sfm;
  if (ss.success && !scene.control_points.empty()) {
    summary->control_points = EvaluateControlPoints(scene);
    LogInfo(kStage, "control points: " + summary->control_points.BriefReport());
  }
  if (!ss.success) {
    LogWarning(kStage, "structure from motion failed (" + ss.message +
                           "); falling back to direct georeferencing");
    scene = std::move(backup);
    summary->mode_used = "direct (SfM failed)";
    Stage(summary, "structure from motion", t);
    RunDirect(options, "direct georeferencing (fallback)", &scene, summary);
    return false;
  }
  summary->mode_used = "sfm";
  summary->images_registered = ss.num_registered;
  if (options.level_strips) {
    LevelingOptions lo = options.leveling;
    if (!(lo.gnss_sigma_m > 0)) lo.gnss_sigma_m = ss.gnss_rms_h_m;
    if (!(lo.gnss_sigma_v_m > 0)) lo.gnss_sigma_v_m = ss.gnss_rms_v_m;
    summary->leveling = LevelToGround(lo, &scene);
    if (!summary->leveling.applied)
      LogInfo("level", Str() << "not levelled: " << summary->leveling.reason << " (tilt "
                             << summary->leveling.tilt_before_deg << " deg, GNSS resolves "
                             << summary->leveling.resolvable_tilt_deg
                             << " deg, camera/ground planes "
                             << summary->leveling.camera_plane_angle_deg << " deg apart)");
  }
  Stage(summary, "structure from motion", t);
  return true;
}

}  // namespace

BuildSummary BuildMosaicFromScene(const BuildOptions& options, Scene scene,
                                  const std::string& output_path, Scene* final_scene) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "build options");
  Timer total;
  BuildSummary summary;
  summary.images_in = static_cast<int>(scene.images.size());
  const std::string work_dir = options.work_dir.empty() ? output_path + ".work" : options.work_dir;
  summary.mode_used = "direct";

  // 1-2. Poses: given (over direct ones), structure from motion (which
  //      poses the scene directly from its own matches first), or direct
  //      georeferencing alone.
  bool sfm_poses = false;  // the poses come from a successful SfM
  const bool sfm_mode = options.poses_path.empty() && options.mode == BuildMode::kSfm;
  if (!sfm_mode) RunDirect(options, "direct georeferencing", &scene, &summary);
  if (!options.poses_path.empty())
    ReadGivenPoses(options, &scene, &summary);
  else if (sfm_mode)
    sfm_poses = RunSfmStage(options, work_dir, &scene, &summary);

  // Direct poses are written like SfM's (for eval-poses).
  if (options.poses_path.empty() && !sfm_poses && scene.site.valid()) {
    std::filesystem::create_directories(work_dir);
    WritePosesCsv(scene, work_dir + "/poses.csv");
  }

  // 3. Frames for the mosaic: none below --min-agl, none climbing (direct
  //    poses). Given poses are taken as they are.
  if (options.poses_path.empty()) {
    summary.selection =
        sfm_poses ? SelectFramesOverPoints(options.selection, scene, options.ortho.plane_fit)
                  : SelectFramesDirect(options.selection, scene, summary.direct);
  }

  // 4. Orthomosaic; the left-out frames are unposed while it runs and keep
  //    their poses for poses.csv and the report.
  {
    Timer t;
    std::vector<PoseSource> kept_source;
    for (int i : summary.selection.left_out) {
      kept_source.push_back(scene.images[i].pose_source);
      scene.images[i].pose_source = PoseSource::kNone;
    }
    summary.ortho = BuildOrthomosaic(options.ortho, scene, output_path);
    for (size_t k = 0; k < kept_source.size(); ++k)
      scene.images[summary.selection.left_out[k]].pose_source = kept_source[k];
    Stage(&summary, "orthomosaic", t);
  }
  summary.seconds = total.ElapsedSeconds();
  summary.peak_rss_bytes = PeakRssBytes();

  // 5. Quality report.
  if (options.write_report) {
    Timer t;
    WriteBuildReport(summary, scene, output_path, &summary.report_json_path,
                     &summary.report_md_path);
    summary.timings.push_back({"report", t.ElapsedSeconds(), PeakRssBytes()});
  }
  if (final_scene) *final_scene = std::move(scene);
  return summary;
}

BuildSummary BuildMosaic(const BuildOptions& options, const std::string& frames_dir,
                         const std::string& output_path) {
  Timer t;
  FramesFolderSummary input;
  Scene scene = LoadFramesFolder(frames_dir, options.input, &input);
  const double load_s = t.ElapsedSeconds();
  ThrowIfCancelled();
  BuildOptions o = options;
  BuildSummary summary;
  // The report needs the input summary: run without it, then write it.
  o.write_report = false;
  Scene final_scene;
  summary = BuildMosaicFromScene(o, std::move(scene), output_path, &final_scene);
  summary.input = input;
  summary.timings.insert(summary.timings.begin(), {"load frames", load_s, 0});
  summary.seconds += load_s;
  if (options.write_report) {
    Timer r;
    WriteBuildReport(summary, final_scene, output_path, &summary.report_json_path,
                     &summary.report_md_path);
    summary.timings.push_back({"report", r.ElapsedSeconds(), PeakRssBytes()});
  }
  return summary;
}

}  // namespace evortho
