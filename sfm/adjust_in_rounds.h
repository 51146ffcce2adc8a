// SfM stage 6: rounds of re-triangulation, outlier rejection and bundle
// adjustment with decreasing thresholds (SfmOptions::round_thresholds_px):
// before each round every track is re-checked against the current poses
// (sfm/triangulate_tracks.h), images with fewer than 6 observations sit the
// round out, the round's options come from sfm/round_options.h, and the
// weights are re-estimated after it. The final model keeps the observations
// within the last threshold.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "sfm/bundle_adjustment.h"
#include "sfm/features.h"
#include "sfm/reconstruction.h"
#include "sfm/triangulate_tracks.h"

namespace evortho {

enum class RoundsOutcome {
  kAdjusted,
  kBundleFailed,  // a round's solve gave no usable solution
};

struct RoundsResult {
  RoundsOutcome outcome = RoundsOutcome::kAdjusted;
  std::string message;  // the failed round's solver message
};

struct RoundInputs {
  const std::vector<ImageFeatures>* features = nullptr;
  const std::map<int, Camera>* camera_priors = nullptr;  // cameras before SfM
  const std::vector<char>* active = nullptr;             // images in the model
};

// Rounds `first_round`.. of options.round_thresholds_px on `work` and
// `model` (tracks and their states). `ba` carries the weights from round to
// round (and holds the last round's options on return); each round's
// summary is appended to `rounds`. Throws evortho::Cancelled when asked to.
RoundsResult AdjustInRounds(const SfmOptions& options, int first_round, const RoundInputs& in,
                            Scene* work, TrackModel* model, BundleAdjustmentOptions* ba,
                            std::vector<BundleAdjustmentSummary>* rounds);

}  // namespace evortho
