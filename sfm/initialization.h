// Stage 5a of SfM: initial camera poses without incremental registration.
//
// Nadir survey images of near-planar ground are related by similarities.
// A global linear "layout" solves, for every image i, the 2D similarity
// that maps its undistorted, normalised image coordinates w = (x, -y) (the
// sign makes the image-to-map map orientation preserving) to the ground:
//     g = [a_i -b_i; b_i a_i] w + t_i,
// from all verified matches (g_a = g_b), in the spirit of global
// image-mosaicking by least squares (e.g. Kekec et al. 2014; Capel 2004).
// Then h_i = |(a_i, b_i)| is the height above ground, atan2(-b_i, a_i) the
// heading of the image top and t_i the ground point of the principal ray.
// First pass from the images alone (one reference image fixes the gauge),
// mapped to GNSS by a robust 2D similarity. Then, with GNSS, a second pass
// anchors each camera's nadir point (an image point shared by the
// component, measured on the first pass) to its GNSS position, holds the
// scale by one linear constraint (heights from GNSS baselines) and rejects
// pairs that contradict the anchored layout: false pairs of weak night
// frames bend a layout from images alone by tens of metres. The ground
// height is median(GNSS up - h_i). Without GNSS the first pass is the
// result (arbitrary units). Rotations are nadir at the layout's heading;
// given attitudes (CSV / XMP) are checked against them and applied by
// sfm/given_attitudes.h. Iteratively reweighted (Huber) against wrong
// matches and relief. Bundle adjustment then refines tilt, relief and the
// rest.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/matching.h"

namespace evortho {

struct InitializationOptions {
  // Inlier matches per verified pair used by the layout (evenly sampled).
  int max_matches_per_pair = 60;
  // GNSS prior sigma of the layout (m) when the receiver gives none.
  double gnss_sigma_m = 3.0;
  // Iteratively reweighted least-squares passes (Huber weights).
  int irls_iterations = 4;
  // Huber threshold in robust standard deviations of the match residuals.
  double huber_k = 2.0;
  // Connected components (by verified pairs) smaller than this are not
  // initialised (they stay unregistered).
  int min_component_size = 3;
  // With GNSS, after the similarity: re-solve the layout with priors that
  // put each camera's nadir point (an image point shared by the component,
  // from the first layout) on its GNSS position, sigma = the receiver's, at
  // least height x tan(anchor_tilt_deg) (tilts move the nadir point) and
  // min_anchor_sigma_m; pairs whose median residual exceeds
  // max_pair_residual_sigmas robust sigmas (and min_pair_residual_fraction
  // of the height) are rejected whole. A layout from images alone drifts on
  // false pairs (night RGB frames: 28 m RMS from RTK GNSS, heights 7 m for
  // 40 m).
  bool anchor_to_gnss = true;
  double anchor_tilt_deg = 1.0;
  double min_anchor_sigma_m = 0.05;
  double max_pair_residual_sigmas = 5.0;
  // ... and at least this fraction of the height (the planar layout leaves
  // true pairs across lines a few decimetres; false ones are metres off).
  double min_pair_residual_fraction = 0.05;
  bool Check(std::string* error) const;
};

struct InitializationSummary {
  int num_components = 0;  // with >= min_component_size images
  int largest_component = 0;
  int num_initialized = 0;
  bool used_gnss = false;
  double ground_up_m = 0;      // estimated ground height (world up, m)
  double median_height_m = 0;  // median h_i (m, or layout units without GNSS)
  double gnss_rms_m = 0;       // horizontal RMS of layout centres vs GNSS
  double match_sigma_m = 0;    // robust std of match residuals on the ground
  double seconds = 0;
};

// Sets cam_from_world of initialised images (pose_source untouched) and
// marks them in `initialized` (one flag per scene image).
InitializationSummary InitializePoses(const InitializationOptions& options,
                                      const std::vector<ImageFeatures>& features,
                                      const std::vector<TwoViewGeometry>& geometries, Scene* scene,
                                      std::vector<char>* initialized);

// The nadir world_from_cam rotation for a heading (degrees clockwise from
// north of the image top).
Eigen::Matrix3d NadirWorldFromCam(double heading_deg);

}  // namespace evortho
