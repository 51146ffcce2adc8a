// Fusion of RGB with an event-reconstructed gray image (issue 6, stage 6),
// in the pansharpening framework (Vivone et al., "A Critical Comparison
// Among Pansharpening Algorithms", IEEE TGRS 2015). With band weights w_k
// summing to 1 and W = sum_k w_k X_k:
//  - brovey: X'_k = X_k * P / W
//  - esri:   X'_k = X_k + (P - W)
//  - mean:   X'_k = (X_k + P) / 2
//  - gsa:    Gram-Schmidt adaptive (Aiazzi, Baronti, Selva, IEEE TGRS 2007):
//            I = sum a_k X_k + b fitted by least squares to the low-passed P,
//            P matched to I in mean/std, X'_k = X_k + g_k (P - I) with
//            g_k = cov(X_k, I) / var(I).
//  - glp:    multiresolution detail injection (MTF-GLP with regression
//            gains, Aiazzi et al. 2006): D = P' - G_sigma * P' with P' = P
//            matched to W, X'_k = X_k + g_k D, g_k = cov(X_k, W)/var(W).
//  - quality: per-pixel weights from the measured quality of each input
//            (RGB noise, clipping, blur; events/quality_fusion.h).
// (`night`, a confidence-weighted fusion whose event term measurably
// contributed nothing, was removed in issue 19; the name is an error.)
// All images are float in [0, 1]; results are clamped to [0, 1].
#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "events/quality_fusion.h"

namespace evortho {

struct FusionOptions {
  // Weights of R, G, B for the intensity W (sum 1).
  std::array<double, 3> weights_rgb = {1.0 / 3, 1.0 / 3, 1.0 / 3};
  // Low-pass sigma for gsa (fit) and glp (detail split) (px).
  double lowpass_sigma_px = 2.0;
  QualityFusionOptions quality;
  bool Check(std::string* error) const;
};

struct FusionInputs {
  cv::Mat rgb;         // CV_32FC3 in [0,1], BGR order as OpenCV
  cv::Mat pan;         // CV_32F in [0,1]: the normalised event frame
  cv::Mat log_events;  // CV_32F raw log-intensity estimate (quality); optional
  cv::Mat activity;    // CV_32F events per pixel; optional, unused by the methods
  cv::Mat valid;       // CV_8U mask of pixels used for statistics; optional
};

// The fusion methods known to Fuse().
const std::vector<std::string>& FusionMethodNames();

// "unknown fusion method 'X' (known: ...)"; for a removed method, what
// replaces it.
std::string UnknownFusionMethodMessage(const std::string& method);

// Fuses with the named method; throws evortho::Error for an unknown name or
// mismatched inputs. Returns CV_32FC3 in [0, 1].
cv::Mat Fuse(const std::string& method, const FusionOptions& options, const FusionInputs& inputs);

cv::Mat FuseBrovey(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan);
cv::Mat FuseEsri(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan);
cv::Mat FuseMean(const cv::Mat& rgb, const cv::Mat& pan);
cv::Mat FuseGsa(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan,
                const cv::Mat& valid = {});
cv::Mat FuseGlp(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan,
                const cv::Mat& valid = {});

// W = sum_k w_k X_k (weights given in R, G, B order; image is BGR).
cv::Mat Intensity(const cv::Mat& rgb, const std::array<double, 3>& weights_rgb);

}  // namespace evortho
