// The `build` pipeline: frames folder -> direct georeferencing -> structure
// from motion (unless --mode direct or --poses) -> orthomosaic GeoTIFF ->
// quality report. Stages are numbered and skippable, each with its own
// options and summary. Public header: no solver or IO library types (the
// SfM options are plain settings; Ceres and FLANN stay in sfm/*.cc).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "io/frames_folder.h"
#include "ortho/frame_selection.h"
#include "ortho/orthomosaic.h"
#include "sfm/control_points.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/leveling.h"
#include "sfm/reconstruction.h"
#include "sfm/registration_report.h"

namespace evortho {

enum class BuildMode {
  kDirect,  // GNSS + attitude only (documented fallback)
  kSfm,     // structure from motion seeded by GNSS (default)
};

struct BuildOptions {
  BuildMode mode = BuildMode::kSfm;
  FramesFolderOptions input;
  DirectGeorefOptions direct;
  // Frames left out of the mosaic (--min-agl; climbs with direct poses).
  // Not applied to given poses (--poses).
  FrameSelectionOptions selection;
  OrthoOptions ortho;
  // Structure from motion: features, matching, bundle adjustment (GNSS
  // sigma and bias model), registration; its defaults are the build's.
  SfmOptions sfm;
  // Ground height sources for the adjustment and direct mode (issue 15):
  // direct.ground_alt_m (--ground-alt, m in the GNSS altitude reference)
  // with sigma ground_alt_sigma_m, or the flying height above the mapped
  // ground (--flight-height, m; the ground is then the median GNSS
  // altitude of the images minus it) with sigma flight_height_sigma_m.
  double ground_alt_sigma_m = 0.5;
  std::optional<double> flight_height_m;
  double flight_height_sigma_m = 1.0;
  // Level single-strip reconstructions (sfm/leveling.h).
  bool level_strips = true;
  LevelingOptions leveling;
  // Known poses (file,easting,northing,up,qw,qx,qy,qz or the simulator's
  // truth/poses.csv, matched by time); skips SfM.
  std::string poses_path;
  // Ground control points (ODM gcp_list.txt) in the adjustment, and
  // checkpoints held out and evaluated (sfm/control_points.h).
  std::string gcp_path;
  std::string checkpoints_path;
  ControlPointOptions control_points;
  // Sensor rows to use from a truth poses file ("cam0" event, "cam1" RGB);
  // empty = all rows.
  std::string poses_sensor;
  // Work folder for caches and the SfM model; empty = <output>.work
  std::string work_dir;
  // Resume from the work folder: features, matches and the SfM result of an
  // earlier (possibly killed) run with the same inputs and options are used
  // instead of computed (--no-cache: off; the caches are still written).
  bool read_cache = true;
  // Write <output>.report.json and <output>.report.md with pictures.
  bool write_report = true;

  bool Check(std::string* error) const;
};

// What SfM did, in plain types (for reports and library users).
struct SfmReport {
  bool ran = false;
  bool success = false;
  std::string message;
  int num_images = 0;
  int num_registered = 0;
  std::vector<std::string> unregistered;
  // Each unregistered image with its reason and the pairs tried.
  std::vector<UnregisteredImage> unregistered_images;
  int num_neighbour_poses = 0;  // unregistered, posed from a registered neighbour
  int num_axis_outliers = 0;    // unregistered: optical axis far from the others
  int num_points = 0;
  int median_keypoints = 0;
  int median_matches = 0;  // median verified inliers per pair
  int num_verified_pairs = 0;
  // Lost pairs matched again (issue 22): guided by the direct poses, by the
  // model; images registered by PnP after the first model.
  int num_pairs_recovered_by_priors = 0, num_pairs_tried_by_priors = 0;
  int num_pairs_recovered_by_model = 0, num_pairs_tried_by_model = 0;
  int num_registered_by_pnp = 0;
  double rmse_px = 0;
  double mean_track_length = 0;
  double gnss_rms_h_m = 0;
  double gnss_rms_v_m = 0;
  double focal_initial_px = 0;
  double focal_final_px = 0;
  // How well the GNSS fixes the datum (sfm/datum_uncertainty.h).
  bool datum_valid = false;
  double scale_sigma_percent = 0;
  double horizontal_sigma_m = 0;
  double height_sigma_m = 0;
  double ground_height_sigma_m = 0;
  double horizontal_95_m = 0;
  std::string datum_source;   // where the GNSS sigmas came from
  std::string scale_sources;  // scale sigma per source (DatumUncertainty::ScaleSourcesBrief)
  std::string datum_advice;
  // Given attitudes (XMP gimbal, CSV) against the images
  // (sfm/given_attitudes.h): a one-line summary (empty: none given) and one
  // line per image whose attitude the images contradicted.
  std::string given_attitudes;
  std::vector<std::string> attitude_contradictions;
  double seconds = 0;
  std::string json;  // the SfM summary as JSON
};

struct StageTiming {
  std::string stage;
  double seconds = 0;
  int64_t peak_rss_bytes = 0;  // process peak after the stage
};

// What a build took from the work folder instead of computing it (issue 18).
struct ResumeSummary {
  int features_cached = 0;  // images whose features were read from the cache
  int features_total = 0;
  bool matches = false;  // verified pairs read from the match cache
  int num_verified_pairs = 0;
  bool sfm = false;  // the whole SfM result read from the cache
  std::string sfm_cache_path;
  // Time the resumed stages took in the run that cached them (s).
  double saved_seconds = 0;
  bool any() const { return features_cached > 0 || matches || sfm; }
  // "resumed: features 75/75, matches 412 pairs, SfM from ... (saved N s)"
  std::string BriefReport() const;
};

struct BuildSummary {
  FramesFolderSummary input;
  DirectGeorefSummary direct;
  // `direct` came from structure from motion's own matches (SfM mode: no
  // separate direct pass ran unless SfM failed).
  bool direct_in_sfm = false;
  SfmReport sfm;
  ResumeSummary resumed;
  ControlPointSummary control_points;  // GCP / checkpoint errors after SfM
  LevelingSummary leveling;
  FrameSelectionSummary selection;  // frames left out of the mosaic
  OrthoSummary ortho;
  std::string mode_used;  // "direct", "sfm", "given poses", "direct (SfM failed)"
  int images_in = 0;
  int images_registered = 0;  // by SfM, or given poses
  std::vector<StageTiming> timings;
  double seconds = 0;
  int64_t peak_rss_bytes = 0;
  std::string report_json_path;
  std::string report_md_path;
};

// Builds `output_path` (GeoTIFF) from the frames folder `frames_dir`.
BuildSummary BuildMosaic(const BuildOptions& options, const std::string& frames_dir,
                         const std::string& output_path);

// Same from a scene already in memory (library use). `final_scene`, when
// given, receives the scene with the poses used.
BuildSummary BuildMosaicFromScene(const BuildOptions& options, Scene scene,
                                  const std::string& output_path, Scene* final_scene = nullptr);

}  // namespace evortho
