// Structure from motion, the whole pipeline (issue 4), as numbered stages
// (RunSfm runs them in order, each in a file that says what it does:
// docs/sfm.md, "Stages"):
//  1. features  2. pair selection  3. matching + verification
//  3a. direct poses from the verified time-neighbour pairs (with
//      direct_from_matches)  3b. lost pairs matched again, guided by the
//      direct poses  4. tracks
//  5. initialisation (GNSS-seeded layout) + triangulation
//  6. bundle adjustment rounds with outlier rejection and re-triangulation
//  6e. left-over images registered by PnP and lost pairs matched again,
//     guided by the model; the last rounds again
//  7. fallbacks: frames that cannot be registered keep their direct pose and
//     are flagged (or dropped); a failed SfM leaves the scene untouched and
//     says so in the summary
//  8. output: scene (COLMAP text + PLY + poses CSV) in the work folder.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"
#include "sfm/datum_uncertainty.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/features.h"
#include "sfm/given_attitudes.h"
#include "sfm/gnss_noise.h"
#include "sfm/guided_matching.h"
#include "sfm/initialization.h"
#include "sfm/matching.h"
#include "sfm/pair_selection.h"
#include "sfm/register_leftovers.h"
#include "sfm/registration_report.h"
#include "sfm/rotation_averaging.h"
#include "sfm/tracks.h"
#include "sfm/triangulation.h"

namespace evortho {

struct SfmOptions {
  FeatureOptions features;
  PairSelectionOptions pairs;
  MatchingOptions matching;
  // Stage 3b: candidate pairs that matching lost, matched again in bands
  // predicted by the direct poses (off: no direct poses are trusted). The
  // guided options also serve stage 6e.
  bool guided_prior_matching = true;
  GuidedMatchingOptions guided;
  // Stage 3a: pose the caller's scene by direct georeferencing (`direct`)
  // with the image motion of the time-neighbour pairs that stage 3
  // verified (sfm/direct_from_matches.h), before stage 3b: the direct poses
  // that guide it, start stage 6e and stay with images SfM leaves out, at
  // no second detection and matching. Off: the scene's poses are used as
  // given (a caller that ran DirectGeoreference itself).
  bool direct_from_matches = false;
  DirectGeorefOptions direct;
  TrackOptions tracks;
  InitializationOptions init;
  // Stage 5a': given attitudes (XMP gimbal, CSV) against the layout: their
  // tilt is used, the images decide the heading, contradictions reported.
  GivenAttitudeOptions given_attitudes;
  // Stage 5b: rotations refined from pairwise relative rotations after the
  // layout (skipped when refine_rotations is false).
  bool refine_rotations = true;
  RotationAveragingOptions rotation_averaging;
  TriangulationOptions triangulation;
  BundleAdjustmentOptions bundle;
  // Stage 6e: left-over images and lost pairs after the first model.
  LeftoverOptions leftovers;

  // Work folder: feature cache (features/), match cache (sfm/matches.bin)
  // and outputs (sparse/, sparse.ply, poses.csv). Empty = no cache, no
  // outputs.
  std::string work_dir;
  // Use what the work folder holds from an earlier (possibly killed) run
  // for the same inputs and options: features and matches (--no-cache:
  // off; the caches are still written). Not part of any cache key.
  bool read_cache = true;
  // Outlier threshold per bundle-adjustment round (px), decreasing: before
  // each round observations beyond it are removed and tracks are
  // re-triangulated; the last value is the final model's threshold.
  std::vector<double> round_thresholds_px = {24, 6, 2};
  // Intrinsics are refined from this round on (0-based); earlier rounds fix
  // them, since poses are still far off.
  int refine_intrinsics_from_round = 1;
  // Also refine the focal length and distortion of cameras that come from
  // a calibration file (Scene::calibrated_camera_ids). Off: a flat nadir
  // block with loose (consumer) GNSS trades focal length and k1/k2 against
  // a bent block. On: focal, principal point and distortion are refined
  // (see BundleAdjustmentOptions::refine_calibrated_principal_point).
  bool refine_calibrated_intrinsics = false;
  // Iteration cap and function tolerance of every round but the last (each
  // is followed by re-triangulation anyway).
  int early_round_max_iterations = 30;
  double early_round_function_tolerance = 1e-4;
  // Raise the GNSS prior sigmas to the observed misfit of the camera
  // centres after each round (variance component estimation), so that
  // consumer GNSS claimed at 3 m but 15 m off does not bend the block.
  bool estimate_gnss_sigma = true;
  // When most images carry no claimed accuracy, start from the GNSS white
  // noise seen in the track itself (sfm/gnss_noise.h) instead of the
  // consumer-grade bundle.gnss_sigma_m: RTK fixes without accuracy columns
  // are then weighted as RTK. The prior is set so that its white part
  // (BundleAdjustmentOptions::gnss_bias_fraction) equals the estimate.
  bool estimate_gnss_noise_from_track = true;
  GnssNoiseOptions gnss_noise;
  // Datum uncertainty of the final model and its report thresholds.
  DatumUncertaintyOptions datum;
  // The same on the image side: weight the reprojection residuals of each
  // round by the robust sigma of the previous round (not below the floor),
  // instead of a fixed 1 px. RTK survey: centre RMSE 3.5 -> 2.8 cm, because
  // 0.2 px features no longer yield to the GNSS white noise (docs/sfm.md).
  // Capped at max: a round that diverged (a few points flung far away under
  // the robust loss) must not make the images powerless in the next one.
  bool estimate_reprojection_sigma = true;
  double min_reprojection_sigma_px = 0.05;
  double max_reprojection_sigma_px = 1.0;
  // An image counts as registered with at least this many observations in
  // the final model.
  int min_observations_per_image = 20;
  // SfM as a whole fails below this fraction of images registered.
  double min_registered_fraction = 0.3;
  // Plausibility of the final model; a model failing them is a failed SfM
  // (the caller falls back to direct georeferencing) rather than a wrong
  // mosaic. The focal length may move at most this fraction from its prior.
  double max_focal_change = 0.2;
  // The camera centres may miss the receiver-claimed GNSS positions by at
  // most factor x the median claimed horizontal sigma + offset (RMS, m).
  // Only applied when most registered images carry a claimed accuracy
  // (h_acc); EXIF-only positions have none.
  double max_gnss_misfit_factor = 10.0;
  double max_gnss_misfit_offset_m = 1.0;
  // The median angle between an image's optical axis after SfM and its
  // given attitude (IMU, gimbal; images without one are not checked) may
  // be at most this (deg): a strip can roll about its own line and still
  // reproject well (simulated event frames rolled 39 deg).
  double max_attitude_change_deg = 20.0;
  // A registered image whose optical axis is more than this (deg) from the
  // median axis of its camera's registered images is unregistered: weak
  // night frames folded into small blocks that look 45-95 deg sideways at
  // a 0.65 px RMSE. 0 = off (a camera whose pointing changes in flight,
  // e.g. nadir and oblique shots in one folder).
  double max_axis_deviation_deg = 30.0;
  // Drop unregistered images from the scene instead of keeping their
  // direct pose.
  bool drop_unregistered = false;
  // An unregistered image with GNSS and a time keeps its GNSS position
  // shifted like the nearest registered image in time (within this gap, s)
  // on the same leg (the image lies within 30 deg of that image's line of
  // travel) and, unless it has a given attitude, that image's attitude: a
  // direct pose estimated from weak image motion can be 30 deg and 2 m off,
  // and the frame still goes into the mosaic. 0 = keep direct poses.
  double neighbour_pose_max_gap_s = 5.0;

  bool Check(std::string* error) const;
};

// Where SfM failed (SfmSummary::message says it with the figures).
enum class SfmFailure {
  kNone,
  kTooFewImages,           // fewer than two images
  kNoVerifiedPair,         // no image pair could be verified
  kLayoutTooSmall,         // the layout placed fewer than two images
  kBundleFailed,           // a bundle-adjustment round gave no usable solution
  kTooFewRegistered,       // below min_registered_fraction (or 2)
  kImplausibleFocal,       // focal length moved more than max_focal_change
  kImplausibleGnssMisfit,  // centres miss the receiver-claimed GNSS
  kImplausibleAttitude,    // optical axes turned from the given attitudes
};

struct SfmSummary {
  bool success = false;
  SfmFailure failure = SfmFailure::kNone;
  std::string message;  // why it failed, or a one-line result
  int num_images = 0;
  int num_registered = 0;
  int num_neighbour_poses = 0;            // unregistered images posed from a neighbour
  int num_levelled_components = 0;        // secondary strip components levelled
  int num_axis_outliers = 0;              // unregistered: optical axis far from the others
  std::vector<std::string> unregistered;  // names
  // Every unregistered image with its reason and the pairs tried.
  std::vector<UnregisteredImage> unregistered_images;
  PriorGuidedSummary prior_guided;  // stage 3b
  LeftoverSummary leftovers;        // stage 6e
  GnssNoiseEstimate gnss_noise;     // valid when estimated and used
  DatumUncertainty datum;           // how well the GNSS fixes scale and place
  int num_points = 0;
  int num_observations = 0;
  double rmse_px = 0;  // final reprojection RMSE over kept observations
  double mean_track_length = 0;
  double gnss_rms_h_m = 0;      // camera centres vs GNSS, horizontal RMS
  double gnss_rms_v_m = 0;      // vertical RMS
  double focal_initial_px = 0;  // first camera
  double focal_final_px = 0;
  FeatureSummary features;
  // Stages 2-3b were read from the work folder's match cache (the
  // summaries below are the ones of the run that wrote it).
  bool matches_resumed = false;
  // Stage 3a (direct_from_matches): ran, and its summary.
  bool direct_ran = false;
  DirectGeorefSummary direct;
  PairSelectionSummary pairs;
  MatchingSummary matching;
  TrackSummary tracks;
  InitializationSummary init;
  GivenAttitudeSummary given_attitudes;
  RotationAveragingSummary rotation_averaging;
  std::vector<BundleAdjustmentSummary> bundle_rounds;
  double seconds = 0;
  std::map<std::string, double> cpu_seconds;  // per stage (process CPU time)
  int64_t peak_rss_bytes = 0;
  std::string BriefReport() const;
  // JSON object (quality report).
  std::string ToJson() const;
};

// Runs SfM on `scene` (cameras, images with path/pixels and GNSS priors in
// the site's ENU frame, poses possibly set by direct georeferencing). On
// success: registered images get PoseSource::kSfm, cameras are refined,
// scene->points holds the sparse cloud, scene->ground_up_m the median point
// height. Throws evortho::Error for invalid options or an invalid scene.
SfmSummary RunSfm(const SfmOptions& options, Scene* scene);

}  // namespace evortho
