// GNSS noise level from the positions themselves (issue 15): many position
// files (ODM geo.txt, per-image CSVs, EXIF) carry no accuracy, and assuming
// a consumer-grade 3 m for RTK fixes lets the images bend the block and
// change its scale. The white noise of a track shows in how far each fix
// lies from a smooth path through its neighbours: a quadratic in time is
// fitted per axis to each run of `window` consecutive fixes (by time, else
// by order) and the robust spread of the centre residuals, corrected for
// the fit, is the noise estimate. Turns and speed changes add curvature the
// quadratic absorbs; the median discounts the rest. Correlated errors (a
// bias drifting over a minute) do not show here: they stay the job of the
// bias model and of variance component estimation after the adjustment.
#pragma once

#include <string>

#include "core/scene.h"

namespace evortho {

struct GnssNoiseOptions {
  // Consecutive fixes per local fit (odd, >= 5).
  int window = 7;
  // Fewer usable fits than this: no estimate.
  int min_fits = 10;
  // Estimates are not reported below this (m): the quadratic cannot see
  // noise under the flight's own jitter.
  double floor_m = 0.005;
  bool Check(std::string* error) const;
};

struct GnssNoiseEstimate {
  bool valid = false;
  double sigma_h_m = 0;  // per horizontal axis, 1 sigma
  double sigma_v_m = 0;
  int fits = 0;  // local fits used
  int images_with_claimed_accuracy = 0;
  int images_with_gnss = 0;
  std::string BriefReport() const;
};

// White-noise level of the GNSS priors of `scene.images` (prior.valid).
GnssNoiseEstimate EstimateGnssNoise(const GnssNoiseOptions& options, const Scene& scene);

}  // namespace evortho
