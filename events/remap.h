// RGB remap into the event camera (issue 6, stage 5). For every pixel of a
// target camera (the event camera, distorted sensor or undistorted pinhole)
// the ray is intersected with the ground plane at the measured range and the
// ground point is projected into the RGB camera through cam1_from_cam0 and
// the RGB intrinsics and distortion: the plane-induced homography
// H = K1 (R + t n^T / d) K0^-1 (Hartley & Zisserman, sec. 13.1), evaluated
// per pixel so that both cameras' distortions are exact.
#pragma once

#include <opencv2/core.hpp>

#include "core/camera.h"
#include "core/rigid3.h"

namespace evortho {

// Maps (CV_32FC2, target size) for cv::remap: pixel of `source` seen at each
// pixel of `target`, for a ground plane perpendicular to the target camera's
// optical axis at `range_m` (nadir view). Pixels whose ground point falls
// behind the source camera get (-1, -1).
cv::Mat GroundPlaneRemapMap(const Camera& target, const Camera& source,
                            const Rigid3d& source_from_target, double range_m);

// Map that undistorts `distorted` into the pinhole camera `pinhole` (same
// optical centre and orientation).
cv::Mat UndistortMap(const Camera& distorted, const Camera& pinhole);

// The undistorted pinhole version of a camera: same size and K, no
// distortion (a border of the view may be lost or black).
Camera PinholeOf(const Camera& camera);

// cv::remap with bilinear interpolation and a black border; `valid` (if not
// null) receives 255 where the source covered the pixel.
cv::Mat ApplyRemap(const cv::Mat& source_image, const cv::Mat& map, cv::Mat* valid = nullptr);

}  // namespace evortho
