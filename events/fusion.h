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
//  - night:  our noise-aware confidence-weighted fusion for dark, noisy RGB
//            (see NightFusionOptions).
// All images are float in [0, 1]; results are clamped to [0, 1].
#pragma once

#include <array>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

// Night fusion: the seeds found that every fusion passed RGB noise through
// at night. Here the RGB image is split into a denoised base (Gaussian, which
// at night carries the reliable low frequencies) and a detail layer. RGB
// detail is kept in proportion to its local Wiener confidence
// c = max(0, s^2 - n^2) / s^2 (s^2 local detail variance, n^2 noise variance
// estimated from the MAD of the finest detail); where RGB detail is noise,
// the event camera's log-intensity detail E_d = E - G*E takes over, scaled by
// a gain fitted at a coarser band where the denoised RGB is trustworthy, and
// weighted by local event activity. Events are log intensity, so detail is
// injected multiplicatively: X'_k = B_k * exp((1 - c) * a * g * E_d) + c * D_k.
// At night the scene is lit by a few lamps: the RGB image is reflectance
// times a smooth illumination field, while events (log-intensity changes)
// are nearly blind to that field. The result is therefore divided by the
// illumination estimated as a very wide (normalised, masked) Gaussian of
// log Y, rescaled to the mean (homomorphic flattening, as in retinex).
struct NightFusionOptions {
  // Gaussian sigma of the RGB base / detail split (px).
  double base_sigma_px = 2.0;
  // Gaussian sigma of the local variance and activity windows (px).
  double local_sigma_px = 2.0;
  // Activity (events per pixel, locally averaged) at which event detail has
  // half weight; <= 0 ignores activity.
  double activity_half_events = 0.25;
  // Upper limit of the fitted event gain (log units per event unit).
  double max_gain = 5.0;
  // Sigma of the illumination field as a fraction of the image width
  // (0 = no flattening).
  double illumination_sigma_frac = 0.15;
};

struct FusionOptions {
  // Weights of R, G, B for the intensity W (sum 1).
  std::array<double, 3> weights_rgb = {1.0 / 3, 1.0 / 3, 1.0 / 3};
  // Low-pass sigma for gsa (fit) and glp (detail split) (px).
  double lowpass_sigma_px = 2.0;
  NightFusionOptions night;
  bool Check(std::string* error) const;
};

struct FusionInputs {
  cv::Mat rgb;         // CV_32FC3 in [0,1], BGR order as OpenCV
  cv::Mat pan;         // CV_32F in [0,1]: the normalised event frame
  cv::Mat log_events;  // CV_32F raw log-intensity estimate (night); optional
  cv::Mat activity;    // CV_32F events per pixel (night); optional
  cv::Mat valid;       // CV_8U mask of pixels used for statistics; optional
};

// The fusion methods known to Fuse().
const std::vector<std::string>& FusionMethodNames();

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
cv::Mat FuseNight(const FusionOptions& o, const FusionInputs& inputs);

// W = sum_k w_k X_k (weights given in R, G, B order; image is BGR).
cv::Mat Intensity(const cv::Mat& rgb, const std::array<double, 3>& weights_rgb);

}  // namespace evortho
