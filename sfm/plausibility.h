// SfM stage 7: is the final model plausible? A focal length far from its
// prior, camera centres far from trusted GNSS, or optical axes turned far
// from given attitudes mean the block folded on false matches (weak night
// or event imagery), even at a small reprojection error. An implausible
// model is a failed SfM: the caller falls back to direct georeferencing
// rather than making a wrong mosaic.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/reconstruction.h"

namespace evortho {

enum class PlausibilityOutcome {
  kPlausible,
  kFocalMoved,      // a focal length moved more than max_focal_change from its prior
  kGnssMisfit,      // centres miss receiver-claimed GNSS by more than the limit
  kAttitudeTurned,  // median optical axis turned beyond max_attitude_change_deg
};

struct PlausibilityCheck {
  PlausibilityOutcome outcome = PlausibilityOutcome::kPlausible;
  std::string message;  // why not, with the figures; empty when plausible
};

struct PlausibilityInputs {
  const Scene* work = nullptr;                           // the model
  const std::map<int, Camera>* camera_priors = nullptr;  // cameras before SfM
  const std::vector<char>* registered = nullptr;
  const std::vector<char>* active = nullptr;
  // Images whose given attitude (IMU, gimbal) is trusted: not contradicted
  // by the images (GivenAttitudeSummary::trusted); an assumed nadir is not.
  const std::vector<char>* trusted_attitude = nullptr;
  double gnss_rms_h_m = 0;  // registered centres against their GNSS, RMS
};

// The checks in order (focal, GNSS, attitude); the first that fails.
PlausibilityCheck CheckPlausibility(const SfmOptions& options, const PlausibilityInputs& in);

}  // namespace evortho
