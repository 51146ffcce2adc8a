// Why an image stayed out of the model (issue 22): every pair SfM tried for
// it, by which matcher, with what outcome, and one reason per unregistered
// image, so that a report can explain each of them. Plain types only (the
// build report includes this header).
#pragma once

#include <map>
#include <string>
#include <utility>
#include <vector>

#include "core/scene.h"

namespace evortho {

// Which matcher tried a pair.
enum class MatchStage {
  kUnguided,     // FLANN over the whole images (sfm/matching.h)
  kPriorGuided,  // in bands predicted by the direct poses (sfm/guided_matching.h)
  kModelGuided,  // in bands predicted by the model's poses, after it exists
};

enum class PairOutcome {
  kVerified,
  kNoPredictedOverlap,  // the poses say the two images see no common ground
  kTooFewPutative,      // fewer putative matches than verification needs
  kFailedVerification,  // no homography / fundamental matrix with enough inliers
};

struct PairAttempt {
  int image_a = 0, image_b = 0;  // indices into scene.images
  MatchStage stage = MatchStage::kUnguided;
  PairOutcome outcome = PairOutcome::kFailedVerification;
  int num_putative = 0;
  int num_inliers = 0;  // of the better model, kept or not
};

enum class UnregisteredReason {
  kNoFeatures,          // the image gave too few keypoints (unreadable, blank)
  kNoCandidatePairs,    // pair selection paired it with nothing
  kNoVerifiedPair,      // every pair tried failed matching or verification
  kSmallComponent,      // verified pairs only within a group too small to place
  kTooFewObservations,  // placed, but too few observations survived the rounds
  kNo3dOverlap,         // PnP: its matches reach too few triangulated points
  kPnpFailed,           // PnP: RANSAC found too few inliers
  kPnpImplausible,      // PnP: the pose is far from the GNSS position
  kComponentDropped,    // a separate strip whose roll could not be levelled
  kAxisOutlier,         // its optical axis is far from its camera's others
};

std::string MatchStageName(MatchStage stage);
std::string PairOutcomeName(PairOutcome outcome);
std::string UnregisteredReasonName(UnregisteredReason reason);

// One unregistered image, explained.
struct UnregisteredImage {
  std::string name;
  UnregisteredReason reason = UnregisteredReason::kNoVerifiedPair;
  std::string detail;  // one line with the numbers behind the reason
  // Fraction of the image that registered images see on the ground (its
  // final pose against theirs); -1 = unknown (no pose).
  double overlap_with_registered = -1;
  struct Pair {
    std::string partner;
    MatchStage stage = MatchStage::kUnguided;
    PairOutcome outcome = PairOutcome::kFailedVerification;
    int num_putative = 0;
    int num_inliers = 0;
  };
  std::vector<Pair> pairs;  // every attempt, in the order they were made
};

// What the stages of RunSfm record while they run.
struct RegistrationLog {
  std::vector<PairAttempt> attempts;
  // Reasons decided by stages after the model (PnP, levelling, axis check);
  // a later decision replaces an earlier one.
  std::map<int, std::pair<UnregisteredReason, std::string>> decided;
  void Decide(int image_idx, UnregisteredReason reason, const std::string& detail) {
    decided[image_idx] = {reason, detail};
  }
};

struct ExplainInputs {
  const Scene* scene = nullptr;  // final poses (registered and not)
  const std::vector<char>* registered = nullptr;
  const std::vector<char>* initialized = nullptr;  // placed by the layout
  const std::vector<int>* num_keypoints = nullptr;
  const std::vector<std::pair<int, int>>* candidate_pairs = nullptr;
  const RegistrationLog* log = nullptr;
  int min_keypoints = 20;  // fewer = kNoFeatures
  double ground_up_m = 0;  // for the overlap with registered images
  // An image with at least this overlap is logged as a warning.
  double overlap_warning_fraction = 0.5;
};

// One entry per unregistered image, in scene order; each is logged (as a
// warning when registered images see most of it).
std::vector<UnregisteredImage> ExplainUnregistered(const ExplainInputs& in);

// Fraction of image `i` (9 x 9 grid, its current pose) whose ground point at
// height `ground_up_m` falls inside at least one image flagged in `others`.
double OverlapWithImages(const Scene& scene, int i, const std::vector<char>& others,
                         double ground_up_m);

}  // namespace evortho
