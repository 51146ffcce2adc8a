// Levelling of a reconstruction whose GNSS geometry does not fix its tilt.
//
// GNSS position priors fix the tilt of a block only to about
// atan(sigma / spread) — with consumer GNSS (metres off) over a block of a
// hundred metres that is several degrees, and about the axis of a single
// strip nothing at all. The bundle adjustment may then converge to a tilted
// ground, which projects into an oblique, stretched orthomosaic. Mapping
// flights look at ground that is level on average (OpenSfM's "vertical"
// orientation prior makes the same assumption), so when the tilt of a robust
// plane fit to the sparse points lies within `sigma_factor` times what GNSS
// can resolve, the whole scene (cameras and points) is rotated about the
// centroid of the camera centres until that plane is level. A tilt GNSS
// clearly supports (RTK on a real slope) is kept. Consumer GNSS altitude
// also drifts by tens of metres over a flight; the block then tilts with the
// drift, cameras and ground alike. So a tilt is also levelled when the camera
// centres lie on a plane parallel to the ground (constant height above
// ground, as flown) and the vertical GNSS accuracy is poor.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/scene.h"

namespace evortho {

struct LevelingOptions {
  // Horizontal accuracy of the GNSS after adjustment (m), e.g. the misfit
  // of the camera centres; <= 0: take the median prior sigma.
  double gnss_sigma_m = 0;
  // Vertical accuracy (m), e.g. the vertical misfit; <= 0: as horizontal.
  double gnss_sigma_v_m = 0;
  // Level when |tilt| <= sigma_factor * atan(sigma / narrowest spread).
  double sigma_factor = 3.0;
  // Also level when the camera plane is parallel to the ground plane within
  // this angle (deg) and the vertical sigma exceeds min_drift_sigma_v_m.
  double parallel_tolerance_deg = 8.0;
  double min_drift_sigma_v_m = 1.0;
  // Never level more than this (deg): beyond, something else is wrong...
  double max_correction_deg = 45.0;
  // ...unless the altitude drifts (above), the cameras look along the tilted
  // ground's normal (median within max_axis_to_normal_deg: a nadir block
  // tilted as a whole) and at least min_plane_support of the points lie on
  // that ground: then up to max_drift_correction_deg. A narrow block under
  // drifting altitude tilts far (examples/caliterra: 25 m between two strips
  // 18 m apart, 57 deg), and left tilted its mosaic hinged on a ground plane
  // through a few hundred points.
  double max_drift_correction_deg = 80.0;
  double max_axis_to_normal_deg = 15.0;
  double min_plane_support = 0.5;
  // Minimal number of 3D points for a plane fit.
  int min_points = 50;
  // Inlier distance of the plane fit relative to the median flying height.
  double plane_inlier_fraction = 0.1;
  // Do nothing below this tilt (deg).
  double min_correction_deg = 0.5;
  bool Check(std::string* error) const;
};

struct LevelingSummary {
  bool applied = false;
  std::string reason;                  // why (not) applied
  double strip_width_ratio = 0;        // narrow / wide spread of the camera centres
  double tilt_before_deg = 0;          // tilt of the point plane
  double resolvable_tilt_deg = 0;      // what GNSS can fix: atan(sigma / spread)
  double camera_plane_angle_deg = -1;  // between camera and ground planes
  double plane_support = 0;            // fraction of the points on the ground plane
  double axis_to_normal_deg = -1;      // median optical axis to the ground normal
  double rotation_deg = 0;             // applied
};

LevelingSummary LevelToGround(const LevelingOptions& options, Scene* scene);

// A connected component of a model whose camera centres lie on a line (a
// short transit leg between survey lines that matched only itself): GNSS
// fixes its yaw and pitch but not its roll about that line, which the
// bundle adjustment leaves wherever the initialisation put it (on the event
// survey 16-150 deg). The component is rotated about the line, through the
// centroid of its centres, until its ground points are level across the
// line with the cameras above them; along the line GNSS decides. Nothing is
// done when the centres spread across the line by more than
// `resolvable_spread_m` (GNSS resolves the roll there).
enum class ComponentLevelingOutcome {
  kLevelled,
  kTooFewImages,
  kGnssFixesRoll,  // centres spread across the line: nothing to do
  kTooFewPoints,   // roll free, and too few points to level it
  kNoGroundPlane,  // roll free, and no plane in the points
  kVerticalLine,
};

struct ComponentLevelingSummary {
  bool applied = false;
  ComponentLevelingOutcome outcome = ComponentLevelingOutcome::kTooFewImages;
  std::string reason;  // the outcome in words, for logs
  int num_points = 0;
  double across_spread_m = 0;  // RMS distance of the centres from the line
  double rotation_deg = 0;
};

ComponentLevelingSummary LevelComponentAboutAxis(const std::vector<Rigid3d*>& cam_from_world,
                                                 const std::vector<Eigen::Vector3d*>& points,
                                                 double resolvable_spread_m, int min_points = 30);

}  // namespace evortho
