// Strips whose roll GNSS cannot fix. GNSS resolves the roll of a strip of
// images about the line of its centres to atan(sigma / spread across the
// line); below 1 deg it is trusted. A secondary component of a model whose
// centres lie closer to a line than that keeps its level initial tilt under
// a weak optical-axis prior during the bundle adjustment (the solver would
// otherwise wander along its free roll and lose its points behind the
// cameras), and is levelled about its line afterwards (sfm/level_components.h).
#pragma once

#include <vector>

#include <Eigen/Core>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"

namespace evortho {

// RMS distance of points from their principal line (m).
double AcrossLineSpread(const std::vector<Eigen::Vector3d>& xs);

// Spread across a line (m) below which GNSS leaves a strip's roll free:
// median horizontal GNSS sigma of the images (under `options`) / tan 1 deg.
double ResolvableSpreadM(const BundleAdjustmentOptions& options, const Scene& scene);

// True when at least two of `members` carry GNSS and their GNSS positions
// spread across their line by at most `resolvable_spread_m`.
bool IsFreeStrip(const Scene& scene, const std::vector<int>& members, double resolvable_spread_m);

// Weak optical-axis priors (at the current axes) for the images of every
// free strip among components[1..] (the largest is left alone). Returns the
// number of such strips; logs them.
int AddStripAxisPriors(const std::vector<std::vector<int>>& components, const Scene& scene,
                       double resolvable_spread_m, BundleAdjustmentOptions* options);

}  // namespace evortho
