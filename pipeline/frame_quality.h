// Frames against the simulator's truth (issue 19 item 2): each frame of a
// prepare output folder (PREP/events, PREP/rgb, PREP/fused_*) is compared with
// the exact intensity at the event camera at the frame time (SEQ/truth/cam0,
// distorted cam0 geometry, undistorted here with the same map prepare uses).
// Event frames have no absolute brightness, so each frame's 8-bit gray x is
// first mapped to the truth y by the least-squares affine fit a*x + b over the
// compared pixels (FitIntensityAffine); then PSNR (8 bit) and SSIM
// (eval/metrics.h: Gaussian 11x11, sigma 1.5) over those pixels. Compared
// pixels: where the remapped RGB frame of PREP/rgb is valid (non-zero) and
// the undistortion is valid, eroded by `erode_px`.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "eval/metrics.h"

namespace evortho {

struct FrameQualityOptions {
  // Erosion of the compared-pixel mask (px): keeps the SSIM window and the
  // remap's bilinear edge away from invalid pixels.
  int erode_px = 2;
  // Skip the first frame of the folder: at the start of a stream it has no
  // event history.
  bool skip_first = true;
  SsimOptions ssim;
  bool Check(std::string* error) const;
};

struct FrameScore {
  std::string file;
  double t_s = 0;
  double psnr_db = 0;
  double ssim = 0;
};

struct FrameQualitySummary {
  std::vector<FrameScore> frames;
  double mean_psnr_db = 0;
  double mean_ssim = 0;
  // "N frames: PSNR x dB, SSIM y (means after a per-frame affine fit)".
  std::string BriefReport() const;
};

// frames_dir: a folder with frames.csv (file,t) and 8-bit PNGs in the
// undistorted event camera (a prepare output folder); seq_dir: the simulated
// sequence (calib.yaml, truth/cam0/frames.csv). The mask comes from the
// sibling rgb/ folder when it exists. Throws evortho::Error naming the file
// when a truth frame for a frame time is missing.
FrameQualitySummary EvaluateFrames(const FrameQualityOptions& options,
                                   const std::string& frames_dir, const std::string& seq_dir);

// a*x + b fitted to y over mask (least squares; a = 0 when x is constant),
// returned as 8 bit. x8, y8: CV_8U gray of equal size; mask CV_8U.
cv::Mat FitIntensityAffine(const cv::Mat& x8, const cv::Mat& y8, const cv::Mat& mask);

}  // namespace evortho
