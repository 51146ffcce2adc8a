// The options of each bundle-adjustment round of SfM (stage 6), computed
// rather than edited in place. Some settings follow the round (intrinsics
// held in the early rounds, a loss scale following the round's outlier
// threshold, capped iterations before the last round); the weights are
// carried from round to round and re-estimated after each (variance
// component estimation: the image-coordinate sigma from the residuals, the
// GNSS sigma floors from the centres' misfit to the fixes).
#pragma once

#include <set>
#include <vector>

#include <Eigen/Core>

#include "sfm/bundle_adjustment.h"
#include "sfm/gnss_noise.h"
#include "sfm/reconstruction.h"

namespace evortho {

// Before the rounds: when most images carry no claimed accuracy, the GNSS
// white noise read off the track sets the sigmas of the priors without one
// (ba->gnss_sigma_m, gnss_sigma_v_m over the white fraction). Returns the
// estimate when it was used (valid), else an invalid one.
GnssNoiseEstimate WeighGnssFromTrack(const SfmOptions& options, const Scene& work,
                                     BundleAdjustmentOptions* ba);

// The options of round `round` (0-based, of options.round_thresholds_px):
// `carried` (the weights so far) with the round's refinement flags, loss
// scale, iteration cap and tolerance; calibrated cameras held unless
// options.refine_calibrated_intrinsics.
BundleAdjustmentOptions RoundOptions(const SfmOptions& options,
                                     const BundleAdjustmentOptions& carried, int round,
                                     const std::set<int>& calibrated_camera_ids);

// RMS per axis (east, north, up; m) of the camera centres of the `active`
// images with a finite GNSS prior against it; returns how many there were
// (rms = 0 when none).
int GnssMisfitRms(const Scene& scene, const std::vector<char>& active, Eigen::Vector3d* rms);

// After round `round` (summary `result`): the image-coordinate sigma from
// its a posteriori sigma (clamped) and the GNSS sigma floors raised to the
// centres' misfit (>= 3 images), as the options ask.
void UpdateRoundWeights(const SfmOptions& options, int round, const BundleAdjustmentSummary& result,
                        const Scene& work, const std::vector<char>& active,
                        BundleAdjustmentOptions* ba);

}  // namespace evortho
