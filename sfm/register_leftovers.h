// Stage 6e of SfM (issue 22): once a first model exists, register the images
// it left out and match again the pairs it lost, with the model as the
// guide: the second pass of the pair graph.
//  - Candidate pairs of two registered images that failed before are
//    matched in narrow bands around the epipolar segments the model's poses
//    and point heights predict (sfm/guided_matching.h).
//  - A left-over image is matched with the registered images it overlaps
//    (its candidate pairs, then others by predicted overlap) from a pose
//    guess (its registered neighbour in time, else its direct pose shifted
//    like the model), guided in wide bands and unguided; matches that reach
//    triangulated points give 2D-3D correspondences for RANSAC PnP (USAC,
//    the seed from the data). An accepted pose is checked against GNSS and
//    its camera's other optical axes, then the image is matched again in
//    narrow bands of that pose; those pairs and its PnP inliers join the
//    tracks, and the bundle rounds that follow adjust it.
// Each failed image gets a reason in the RegistrationLog.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/guided_matching.h"
#include "sfm/matching.h"
#include "sfm/registration_report.h"
#include "sfm/tracks.h"

namespace evortho {

struct LeftoverOptions {
  // Passes of recovery + bundle rounds while a pass adds pairs (0 = off).
  int max_passes = 2;
  // Bundle rounds after a pass: the last this many of
  // SfmOptions::round_thresholds_px.
  int bundle_rounds = 2;
  // The same after a pass that posed no image by PnP (only pairs of
  // registered images recovered): their poses are final-round poses, so the
  // rebuilt tracks need only the last round.
  int bundle_rounds_pairs_only = 1;
  // Match again the lost candidate pairs of two registered images (more
  // and longer tracks).
  bool rematch_registered_pairs = true;
  // A left-over image is matched with at most this many registered images.
  int max_partners = 12;
  // Its first pose guess comes from its registered neighbour in time on the
  // same leg within this gap (s; sfm/neighbour_poses.h).
  double neighbour_max_gap_s = 5.0;
  // PnP RANSAC inlier threshold (px), confidence and iterations.
  double pnp_threshold_px = 4.0;
  double pnp_confidence = 0.9999;
  int pnp_max_iterations = 10000;
  // A PnP pose needs this many inliers and this fraction of the 2D-3D
  // correspondences.
  int min_pnp_inliers = 30;
  double min_pnp_inlier_ratio = 0.15;
  // Its centre may lie at most max_centre_offset_m + 3 x the RMS scatter of
  // the registered images' (model - GNSS) offsets from its GNSS position
  // shifted by their median offset.
  double max_centre_offset_m = 5.0;
  // Its optical axis at most this far (deg) from the median of its camera's
  // registered images.
  double max_axis_deviation_deg = 30.0;
  bool Check(std::string* error) const;
};

struct LeftoverSummary {
  int passes = 0;
  int num_leftovers = 0;          // images the first model left out
  int num_pairs_rematched = 0;    // lost pairs of registered images tried again
  int num_pairs_recovered = 0;    // of those, verified now
  int num_pnp_tried = 0;          // left-over images with 2D-3D correspondences
  int num_registered_by_pnp = 0;  // posed by PnP (registered if the rounds keep them)
  double seconds = 0;
};

// What one pass reads.
struct LeftoverInputs {
  const std::vector<ImageFeatures>* features = nullptr;
  const std::vector<std::pair<int, int>>* candidate_pairs = nullptr;
  const Scene* direct = nullptr;  // direct poses (RunSfm's input scene)
  const std::vector<Track>* tracks = nullptr;
  const std::vector<TrackState>* states = nullptr;  // after the last round
  int min_observations = 20;                        // an image counts as registered with this many
};

// One pass. Images posed by PnP get their pose in `work` and the `active`
// flag; new verified pairs are appended to `geometries` (to rebuild the
// tracks from), attempts and failures to `log`. Accumulates into `summary`;
// returns the number of pairs added.
int RegisterLeftoversPass(const LeftoverOptions& options, const GuidedMatchingOptions& guided,
                          const MatchingOptions& verification, const LeftoverInputs& in,
                          Scene* work, std::vector<char>* active,
                          std::vector<TwoViewGeometry>* geometries, RegistrationLog* log,
                          LeftoverSummary* summary);

// RANSAC PnP (OpenCV USAC, MSAC score) of one image from 2D-3D
// correspondences (distorted pixels, world points); `seed` fixes the
// sampling. Inliers counted by the returned pose within threshold_px.
struct PnpResult {
  bool success = false;
  Rigid3d cam_from_world;
  int num_correspondences = 0;
  int num_inliers = 0;
  std::vector<int> inliers;  // indices into the correspondences
};
PnpResult SolvePnpRansac(const LeftoverOptions& options, const Camera& camera,
                         const std::vector<Eigen::Vector3d>& points_in_world,
                         const std::vector<Eigen::Vector2d>& pixels, uint64_t seed);

}  // namespace evortho
