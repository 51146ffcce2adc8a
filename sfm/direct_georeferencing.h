// Direct georeferencing: camera poses from GNSS positions and attitude (given
// yaw/pitch/roll, else nadir with the heading estimated from image motion and
// the track), and the ground height estimated from the data. This is the
// documented fallback mode (`build --mode direct`) and the initialisation of
// structure from motion.
#pragma once

#include <optional>
#include <string>

#include "core/scene.h"

namespace evortho {

struct DirectGeorefOptions {
  // Ground altitude in the GNSS altitude reference (m); overrides estimation.
  std::optional<double> ground_alt_m;
  // Estimate heading and flying height from feature motion between frames
  // consecutive in time (ORB + RANSAC similarity on downscaled copies).
  bool use_image_motion = true;
  // Long side of the downscaled copies used for image motion (px).
  int motion_image_size_px = 800;
  // Frames farther apart than this (m) are not paired for image motion.
  double max_pair_baseline_m = 60;
  // Minimal GNSS baseline for a pair to be used (m): shorter ones are noise.
  double min_pair_baseline_m = 1.0;
  // When the ground comes from image motion, also set each camera's height
  // from its own image motion (consumer GNSS altitude drifts).
  bool use_image_motion_heights = true;
  // Used when nothing else gives the ground: flying height above ground (m).
  double fallback_agl_m = 50;

  bool Check(std::string* error) const;
};

struct DirectGeorefSummary {
  int images_posed = 0;
  int images_with_attitude = 0;   // given yaw/pitch/roll
  int pairs_measured = 0;         // consecutive pairs with image motion
  int heights_from_image_motion = 0;  // cameras placed at their measured height
  std::string ground_source;      // "--ground-alt", "relative altitude", "image motion", "fallback"
  double ground_up_m = 0;         // ground height in the world frame
  double median_agl_m = 0;        // flying height above that ground
  double seconds = 0;
};

DirectGeorefSummary DirectGeoreference(const DirectGeorefOptions& options, Scene* scene);

}  // namespace evortho
