// Direct georeferencing: camera poses from GNSS positions and attitude (given
// yaw/pitch/roll, else nadir with the heading estimated from image motion and
// the track), and the ground height estimated from the data. This is the
// documented fallback mode (`build --mode direct`) and the initialisation of
// structure from motion.
//
// Image motion between frames close in time is a similarity (ORB + RANSAC):
// its translation over a GNSS baseline gives the flying height, its scale the
// ratio of the two heights. A pair whose scale changes (a climb or descent)
// measures vertical motion, not height. Frames in a fast climb or descent
// (GNSS vertical speed or image scale rate) are flagged for the mosaic to
// leave out, and so are frames too low above the ground (pipeline/build.h
// applies the build's --min-agl to `DirectFrame::agl_m`).
//
// The image motion comes from ORB on downscaled copies, or (structure from
// motion: sfm/direct_from_matches.h) from matches measured elsewhere, so
// that SfM does not detect and match the frames a second time.
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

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
  // Each frame is paired with the next this many frames in time (>= 1).
  int pair_neighbours = 4;
  // Frames farther apart than this (m) are not paired for image motion.
  double max_pair_baseline_m = 60;
  // Minimal GNSS baseline for a pair to measure height or heading (m):
  // shorter ones are GNSS noise. Shorter pairs still measure scale change.
  double min_pair_baseline_m = 1.0;
  // Window of the local quadratic through the horizontal GNSS positions
  // that smooths them (s; 0 = raw positions), for the baselines of image
  // motion and (smooth_positions) the camera positions; only when the
  // white noise of the track (sfm/gnss_noise.h) is at least
  // min_noise_to_smooth_m: the quadratic misses a few decimetres at speed
  // ramps, less than consumer noise (a metre), more than RTK's.
  double smoothing_window_s = 3;
  double min_noise_to_smooth_m = 0.2;
  bool smooth_positions = true;
  // Sigma of the image rotation between two frames (deg), against the
  // yaws from baselines.
  double pair_rotation_sigma_deg = 0.3;
  // A pair measures the flying height only when its image centre moves at
  // least this many times farther than the scale change moves the image
  // corners (|scale - 1| x half the diagonal); a zoom-like pair (a climb:
  // heights 34 m and 35 m differ by 3 %, 10 px at the corners of a 400 x 300
  // frame) measures vertical motion, not height.
  double min_translation_over_zoom = 3;
  // When the ground comes from image motion or the range finder, also use
  // each camera's flying height from image motion (consumer GNSS altitude
  // drifts): weighted with its range or GNSS height by their sigmas. A
  // camera with a range reading is placed at it (above that ground).
  bool use_image_motion_heights = true;
  // A camera's height from image motion is the weighted median of the pairs
  // of the level frames within this window around it (s; 0 = its own pairs
  // only), its sigma their robust spread: one frame's few pairs are noisy
  // under consumer GNSS.
  double height_window_s = 3;
  // A camera's height from image motion is refused (it keeps its GNSS
  // height) when it differs from its GNSS height above the ground by more
  // than this many sigmas of the difference (GNSS vertical and image sigmas
  // combined).
  double height_check_sigmas = 3;
  // GNSS vertical sigma when the input gives none (m).
  double gnss_sigma_v_m = 3;
  // Range finder sigma when the frames folder gives none (m).
  double range_sigma_m = 0.3;
  // Frames climbing or descending faster than this (m/s) are flagged for the
  // mosaic to leave out; 0 = no limit. Survey lines are flown level, so
  // this is the take-off and landing. The speed is the image scale rate
  // where a pair measures it, else the GNSS vertical speed (over the window
  // below, good to about 0.5 m/s with a consumer receiver's 2.5 m).
  double max_vertical_speed_mps = 1.5;
  // Width of the window of the least-squares line through the GNSS heights
  // that gives a frame's vertical speed (s; the nearest frame on each side
  // is added when the window holds fewer than three).
  double vertical_speed_window_s = 4;
  // Used when nothing else gives the ground: flying height above ground (m).
  double fallback_agl_m = 50;

  bool Check(std::string* error) const;
};

// The similarity p_b = scale R p_a + t between two nadir frames a, b (a
// before b in time), on undistorted pinhole pixels relative to the
// principal point (focal (fx + fy) / 2, full resolution). With flying
// heights H_a, H_b and horizontal baseline B: scale = H_a / H_b and the
// principal point's ground point moves by f B / H_b (`centre_flow`).
struct DirectPairMotion {
  int a = 0, b = 0;                                       // indices into Scene::images
  Eigen::Vector2d centre_flow = Eigen::Vector2d::Zero();  // px
  double scale = 1;
  // Image rotation (deg, x right / y down); the yaw of b is that of a minus it.
  double rotation_deg = 0;
};

// Where the image motion of direct georeferencing came from.
enum class ImageMotionSource {
  kNone,        // not measured (use_image_motion false, fewer than two images)
  kOrb,         // ORB on downscaled copies (the direct pass's own)
  kGivenPairs,  // pairs measured by the caller (SfM's verified matches)
};
// "none", "ORB", "SfM matches".
const char* ImageMotionSourceName(ImageMotionSource source);

// The frame pairs whose image motion direct georeferencing uses: each frame
// with its next `pair_neighbours` frames in time (a before b), from the same
// camera and at most max_pair_baseline_m apart.
std::vector<std::pair<int, int>> ImageMotionPairs(const DirectGeorefOptions& options,
                                                  const Scene& scene);

// The similarity of matched undistorted points (pa[k] in a, pb[k] in b, as
// in DirectPairMotion) by RANSAC (3 px); nullopt below 20 matches or
// inliers, or for an implausible scale.
std::optional<DirectPairMotion> FitPairMotion(const std::vector<Eigen::Vector2f>& pa,
                                              const std::vector<Eigen::Vector2f>& pb);

// Where the ground height of direct georeferencing comes from.
enum class GroundSource {
  kGroundAlt,         // --ground-alt
  kRange,             // the range finder (Image::range_m) below the GNSS altitudes
  kRelativeAltitude,  // DJI RelativeAltitude (XMP) below the GNSS altitudes
  kImageMotion,       // flying heights from image motion below the GNSS heights
  kFallback,          // no data: the assumed flying height below the cameras
};
// "--ground-alt", "range finder", "relative altitude (XMP)", "image motion",
// "fallback (assumed flying height)".
const char* GroundSourceName(GroundSource source);

// Where a camera's height comes from.
enum class DirectHeightSource {
  kGnss,         // its GNSS (or given) altitude
  kImageMotion,  // GNSS (or range) and image motion heights, weighted by their sigmas
  kRange,        // its range finder reading (nadir: the height above the ground)
  kRefused,      // image motion measured one that disagreed with GNSS / range: those kept
};

// What direct georeferencing found for one image (index-aligned with
// Scene::images).
struct DirectFrame {
  double agl_m = 0;  // camera height above the estimated ground (m)
  // GNSS vertical speed (m/s, + = climbing); NaN when too few neighbours.
  double vertical_speed_mps = std::numeric_limits<double>::quiet_NaN();
  // Vertical speed from the image scale change to its neighbours (m/s);
  // NaN without a measured pair.
  double image_vertical_speed_mps = std::numeric_limits<double>::quiet_NaN();
  bool vertical_motion = false;  // faster than max_vertical_speed_mps
  DirectHeightSource height_source = DirectHeightSource::kGnss;
};

struct DirectGeorefSummary {
  int images_posed = 0;
  int images_with_attitude = 0;       // given yaw/pitch/roll
  int pairs_measured = 0;             // pairs with a similarity from image motion
  int pairs_height = 0;               // of those, measuring the flying height
  int pairs_zoom = 0;                 // of those, zoom-like: measuring vertical motion
  int heights_from_image_motion = 0;  // cameras whose height uses image motion
  int heights_refused = 0;            // image-motion heights that disagreed with GNSS
  int frames_vertical_motion = 0;     // frames in a fast climb or descent
  ImageMotionSource motion_source = ImageMotionSource::kNone;
  double gnss_white_noise_m = 0;    // per horizontal axis, from the track (NaN: too few fixes)
  bool positions_smoothed = false;  // baselines (and positions) from the smoothed track
  GroundSource ground_source = GroundSource::kFallback;
  double ground_up_m = 0;           // ground height in the world frame
  double ground_scatter_m = 0;      // robust sigma of the pairs' ground heights (image motion)
  double median_agl_m = 0;          // flying height above that ground
  std::vector<DirectFrame> frames;  // per image
  double seconds = 0;
};

// Poses every image of `scene` and sets scene->ground_up_m. With `motions`,
// the image motion is taken from them (pairs of ImageMotionPairs measured by
// the caller) instead of being measured here.
DirectGeorefSummary DirectGeoreference(const DirectGeorefOptions& options, Scene* scene,
                                       const std::vector<DirectPairMotion>* motions = nullptr);

}  // namespace evortho
