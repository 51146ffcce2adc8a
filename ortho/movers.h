// Moving objects in the overlaps: where the frames that feed a pixel disagree
// strongly after exposure compensation (a car that moved between them), the
// pixel is taken from one frame only and not blended, so that nothing
// appears twice or half-transparent.
//
// Per output region, over the frames sampled there (gains applied):
//  1. reference = per-channel median of the frames that see the pixel; it
//     disagrees when a frame that feeds its blend (its label lies within
//     the blend radius) is farther than threshold_levels from it (with two
//     frames: when they differ by that much);
//  2. disagreement narrower than min_width_m (edges, sub-pixel
//     misregistration) is removed by a morphological opening; the rest,
//     dilated by margin_m, is the mover mask;
//  3. inside the mask every pixel takes one frame that agrees with the
//     reference (its own seam frame if it does, else the left or upper
//     neighbour's, so that regions stay whole; where only two frames
//     disagree, the earlier frame, the same choice in every tile) and the
//     mask is composited without blending.
// With three or more views a moving car is outvoted by the ground (it is
// removed); with two, one copy stays, whole.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

struct MoverOptions {
  // Off: every pixel is blended as the seams say. Off by default: on real
  // photos parallax on 3D objects (stacked pipes, roofs) disagrees like a
  // mover and comes out unblended in strips (docs/ortho.md).
  bool enabled = false;
  // Colour distance (L2 over the channels, 8-bit levels, after gains)
  // beyond which a frame disagrees with the reference.
  double threshold_levels = 40;
  // A frame agrees with the reference within this distance (levels) when
  // a pixel inside the mask chooses its frame.
  double agree_levels = 20;
  // Disagreement narrower than this (ground m) is not a mover.
  double min_width_m = 0.3;
  // Margin (ground m) of the mask around the disagreement.
  double margin_m = 0.2;

  bool Check(std::string* error) const;
};

// Resolves movers in one region. `images`: CV_32FC(n), one per sampled
// frame in frame order; `seen`: CV_8U where each frame sees the pixel;
// `label`: CV_32S index into images (-1 = none), changed inside the mask;
// `levels_per_value` turns sample values into 8-bit levels; `res_m` the
// output cell; `blend_radius_px` how far a frame's label reaches in the
// blend. Returns the mover mask (CV_8U, 255 = composite without blending).
cv::Mat ResolveMovers(const MoverOptions& options, const std::vector<cv::Mat>& images,
                      const std::vector<cv::Mat>& seen, double levels_per_value, double res_m,
                      int blend_radius_px, cv::Mat* label);

}  // namespace evortho
