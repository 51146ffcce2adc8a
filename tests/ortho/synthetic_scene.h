// Synthetic ortho test scenes: a textured ground (texture known in UTM, so
// the true mosaic value of every cell is known) rendered into nadir cameras.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/scene.h"
#include "ortho/orthomosaic.h"

namespace evortho::testing {

struct SyntheticSceneOptions {
  int width = 320, height = 240;  // px
  double hfov_deg = 70;
  double altitude_m = 30;  // above the ground
  double ground_up_m = 0;  // ENU height of the ground plane
  int rows = 2, cols = 3;  // frame grid
  double spacing_x_m = 18, spacing_y_m = 14;
  double yaw_deg = 0;
  bool gray = false;
  // Per-frame multiplicative exposure (empty: all 1).
  std::vector<double> gains;
  // Radial distortion k1 (radtan) for all frames.
  double k1 = 0;
  // Spatially varying gain inside the frames (vignetting, gradients), times
  // `gains`: f(frame index from 0, u, v) with u, v in [-1, 1] from the left /
  // top to the right / bottom image border; empty: none.
  std::function<double(int, double, double)> gain_field;
  // 16-bit frames (CV_16U) with sample = value_offset + value_scale x
  // (texture x gain), unquantised to 8 bits; else 8-bit (texture x gain).
  bool sixteen_bit = false;
  double value_offset = 0, value_scale = 257;
};

// Sample value mapping of 16-bit renders: offset + scale x value.
struct Sample16Map {
  double offset = 0, scale = 257;
};

// Texture value (0..255) of channel `ch` (0 B, 1 G, 2 R) at UTM (e, n).
double TextureAt(double e, double n, int ch);

// Site frame used by the synthetic scenes (Texas, UTM 14N).
SiteFrame SyntheticSite();

// A scene with in-memory pixels rendered from TextureAt on the ground
// plane (ENU z = ground_up_m); each ray is intersected exactly.
Scene MakeSyntheticScene(const SyntheticSceneOptions& options);

// Renders one image of the ground for a camera at pose cam_from_world;
// `height_up` gives the ENU height of the ground at ENU (x, y);
// `pixel_gain(u, v)` (optional) multiplies `gain` (u, v as in gain_field).
// `map16` (optional): a CV_16U image mapped by it instead of 8-bit.
cv::Mat RenderGround(const SiteFrame& site, const Camera& cam, const Rigid3d& cam_from_world,
                     bool gray, double gain, const std::function<double(double, double)>& height_up,
                     const std::function<double(double, double)>& pixel_gain = {},
                     const Sample16Map* map16 = nullptr);

// Mean colour step across seamlines against the true texture TextureAt:
// |(M - T)(p) - (M - T)(q)| over 4-neighbours p, q whose labels (UInt16
// GeoTIFF written by OrthoOptions::labels_path) are different frames; the
// texture's own change cancels. Levels; 0 when there is no seam.
// `relative`: the step of the gain M / T instead, times 128 (levels at mid
// grey): blind to a smooth gain field common to the frames (which overlaps
// cannot see and which makes M - T follow the texture's own steps).
double MeanSeamStep(const std::string& mosaic_path, const std::string& labels_path,
                    int64_t* num_pairs = nullptr, bool relative = false);

// Two nadir frames (320x240 px, 70 deg) `spacing_m` apart along east at
// 30 m over flat ground at 0, named PREFIX0.png and PREFIX1.png, posed as
// given. Frame k's pixels are world(x, y, channel, k) (levels) seen from
// its pose moved by render_offset(k) (a pose error; none by default).
Scene TwoNadirFrames(const std::string& prefix, double spacing_m,
                     const std::function<double(double, double, int, int)>& world,
                     const std::function<Eigen::Vector3d(int)>& render_offset = {});

// Ortho options for these small scenes: 0.2 m/px, 128 px tiles, 2 threads.
OrthoOptions SmallOptions();

}  // namespace evortho::testing
