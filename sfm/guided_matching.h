// Guided matching (issue 22): descriptor matching restricted to where two
// poses predict a keypoint's partner, for candidate pairs that unguided
// matching lost. Over a whole image the ratio test rejects a true match
// whose twin lies elsewhere (crop rows, plot grids, roofs), and a pair with
// little overlap drowns in junk; near the prediction both are rare.
//
// A keypoint of image a is a ray; between the lowest and the highest ground
// height it projects into image b as a segment of its epipolar line, and
// the candidates are b's keypoints within a band around that segment. The
// ratio test runs among the candidates, then the mutual check (the same
// from b to a), then the usual verification (VerifyMatches).
//
// Direct-georeferencing poses (before a model exists) are metres and
// degrees off, so their band is wide: a coarse pass on a subset of a's
// keypoints is verified first, then a fine pass matches every keypoint
// within a few pixels of the epipolar line of the fundamental matrix it
// fitted (inside the wide band), as COLMAP's guided matching does after
// verification. A model's poses are close: one pass in a narrow band.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/camera.h"
#include "core/rigid3.h"
#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/matching.h"
#include "sfm/registration_report.h"

namespace evortho {

struct GuidedMatchingOptions {
  // Lowe ratio among the candidates of one band.
  double ratio = 0.8;
  // Keep a match only if it is also the best from b back to a.
  bool mutual_check = true;
  // Half-width (px) of the band around segments predicted by a model's
  // poses (bundle-adjusted, or a fresh PnP pose).
  double model_band_px = 4.0;
  // Direct poses: error of one image relative to another, horizontal
  // position (m) and attitude (deg), and how many sigmas the band spans.
  double prior_position_sigma_m = 2.0;
  double prior_attitude_sigma_deg = 5.0;
  double prior_num_sigmas = 2.0;
  // A band is at most this fraction of the image diagonal wide.
  double max_band_fraction = 0.3;
  // Ground heights of a prediction from direct poses: the ground +- this
  // fraction of the flying height (no points tell the relief yet).
  double prior_relief_fraction = 0.2;
  // Bands wider than this (px) are matched coarse to fine.
  double coarse_band_px = 24;
  // Keypoints of image a used by the coarse pass (evenly strided).
  int coarse_max_keypoints = 2000;
  // Half-width (px) of the fine pass' band around the coarse pass'
  // epipolar lines (or homography, when no fundamental matrix was fitted).
  double fine_band_px = 4.0;
  // A band holds few candidates, so the ratio test among them alone is
  // weak, and the band itself shapes what verification sees: between
  // unrelated images a narrow epipolar band still yields "consistent"
  // matches. So the second nearest neighbour of the ratio test comes from
  // a band at least this wide (half-width, px; keypoints within 2 px of the
  // best left out) ...
  double ratio_min_radius_px = 24;
  // ... and a match is at most this far in descriptor space (L2, Hamming
  // for binary descriptors); 0 = the distance below which this fraction of
  // random (non-matching) pairs of descriptors lie, measured on the images
  // of the verified pairs.
  double max_descriptor_distance = 0;
  double junk_distance_quantile = 0.01;
  // Pairs whose predicted overlap (fraction of image a that image b sees
  // on the ground) is below this are not matched.
  double min_overlap_fraction = 0.1;
  // Threads over pairs (0 = OpenMP default).
  int num_threads = 0;
  bool Check(std::string* error) const;
};

// Where the scene of a pair is, as seen from two poses.
struct PairPrediction {
  const Camera* camera_a = nullptr;
  const Camera* camera_b = nullptr;
  Rigid3d a_from_world, b_from_world;
  // World up (m) of the lowest and highest ground the rays may hit.
  double ground_low_m = 0, ground_high_m = 0;
  // Half-width (px) of the band around a predicted segment (either image).
  double band_px = 0;
  // The same seen from b.
  PairPrediction Swapped() const;
};

// The `quantile` of the distances between descriptors that do not match:
// verified inliers of image a (at most 20 000, evenly sampled) against
// other keypoints of image b; 0 (no limit) without verified pairs.
double JunkDescriptorDistance(const std::vector<ImageFeatures>& features,
                              const std::vector<TwoViewGeometry>& verified, double quantile);

// Band half-width (px) for direct poses seen by `camera` from
// `height_above_ground_m`: the position and attitude sigmas in pixels.
double PriorBandPx(const GuidedMatchingOptions& options, const Camera& camera,
                   double height_above_ground_m);

// Fraction of image a (a 9 x 9 grid) whose ground point at the middle
// height falls inside image b.
double PredictedOverlap(const PairPrediction& prediction);

// What guided matching found for one pair.
struct GuidedMatchCounts {
  bool coarse = false;            // coarse to fine (a wide band)
  int coarse_putative = 0;        // putatives of the coarse pass
  int coarse_inliers = 0;         // its verified inliers (0 when it failed)
  MatchStageCounts final_counts;  // the last pass' ratio and mutual counts
};

// Guided matching and verification of one pair (image indices left 0).
// `putative`, when given, gets the last pass' putative matches (also when
// the pair failed verification: PnP may still use them).
TwoViewGeometry MatchGuided(const GuidedMatchingOptions& options,
                            const MatchingOptions& verification, const ImageFeatures& a,
                            const ImageFeatures& b, const PairPrediction& prediction,
                            GuidedMatchCounts* counts = nullptr,
                            std::vector<std::pair<int, int>>* putative = nullptr);

// The prediction of a pair from direct poses (Image::cam_from_world of
// images with a pose) and the ground height `ground_up_m`: a wide band and
// the ground +- prior_relief_fraction of the flying height. False when an
// image has no pose or flies below the ground.
bool PriorPrediction(const GuidedMatchingOptions& options, const Scene& scene, int a, int b,
                     double ground_up_m, PairPrediction* prediction);

struct PriorGuidedSummary {
  int num_failed = 0;      // candidate pairs unguided matching did not verify
  int num_no_pose = 0;     // an image without a direct pose (or no ground height)
  int num_no_overlap = 0;  // predicted overlap below min_overlap_fraction
  int num_tried = 0;
  int num_recovered = 0;  // verified by guided matching
  int64_t num_inlier_matches = 0;
  double max_descriptor_distance = 0;  // used (GuidedMatchingOptions)
  double seconds = 0;
};

// Stage 3b of SfM: candidate pairs that MatchPairs lost (`failed`), matched
// again in bands predicted by the direct poses of `scene` and its ground
// height (Scene::ground_up_m; without one nothing is tried). Verified pairs
// are appended to `geometries`, every attempt to `attempts`.
PriorGuidedSummary MatchFailedPairsByPriors(const GuidedMatchingOptions& options,
                                            const MatchingOptions& verification,
                                            const std::vector<ImageFeatures>& features,
                                            const Scene& scene,
                                            const std::vector<TwoViewGeometry>& failed,
                                            std::vector<TwoViewGeometry>* geometries,
                                            std::vector<PairAttempt>* attempts);

// Records MatchPairs' results (verified and failed) as unguided attempts.
void LogUnguidedAttempts(const MatchingOptions& verification,
                         const std::vector<TwoViewGeometry>& verified,
                         const std::vector<TwoViewGeometry>& failed,
                         std::vector<PairAttempt>* attempts);

// The outcome of one verification (kVerified, kTooFewPutative below the
// verifier's min_inliers putatives, else kFailedVerification).
PairOutcome OutcomeOf(const TwoViewGeometry& geometry, const MatchingOptions& verification);

}  // namespace evortho
