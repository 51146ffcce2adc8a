// Quality-weighted fusion of RGB and an event frame (issue 19, item 3): per
// pixel and per band, the weight of each input follows its measured error.
//
// The luminance is fused in the log domain (events measure log intensity),
// band by band of a log-Laplacian decomposition (Burt & Adelson 1983):
//   log Y' = log B + sum_k [ w_k D_k,rgb + (1 - w_k) D_k,ev ]
// with D_k = log G_{s_k} x - log G_{s_k+1} x (s = 0, s0, 2 s0, 4 s0, ...) of
// x = Y (the RGB linear luminance, Gaussians normalised over unclipped
// pixels, so saturated areas are filled from around them) and of x = exp(gE)
// (the event frame E with its gain g; Gaussians taken on each side of the
// clipping boundary), B = G_{s_L} Y the RGB base, and
//   w_k = v_ev / (v_rgb + v_ev)          (inverse-variance weights)
// from the error variances of the two estimates of the band:
//   v_rgb = n_k^2(mu)                     RGB noise in the band (Poisson-
//                                         Gaussian model fitted to the frame)
//         + max(0, (1 - tau) e_ev - s_rgb)  detail the events see and RGB
//                                         lacks (blur)
//         -> w_k = 0 where RGB is clipped
//   v_ev  = tau e_ev + v0                 the share tau of the event band
//                                         energy that is artefact
// (s_rgb = local RGB band energy minus its noise, e_ev = local energy of the
// event band). g and tau are measured on the frame in a coarse band where RGB
// detail is trustworthy; with too little of it (night) they are defaults.
// Colour comes from RGB: the chroma X_k / Y blended from the coarsest level
// to the finest with the same weights. When the RGB frame is underexposed
// (mean linear luminance below target_mean_linear / 2) its illumination field
// is flattened and the result exposed to the target mean, both in full from
// 4x underexposure: by night RGB is reflectance times lamp pools, which
// events hardly see. Clean, well-exposed RGB comes out unchanged.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace evortho {

struct QualityFusionOptions {
  // Gaussian sigma of the finest base / detail split (px); the levels of the
  // log-Laplacian decomposition are at 1, 2, 4, ... times it.
  double detail_sigma_px = 2.0;
  // Number of detail bands (each weighed on its own); the base below them
  // comes from RGB.
  int levels = 3;
  // The event gain is fitted in the band G_s - G_2s with this s (px): coarser
  // than the detail, where RGB blur and noise hurt least.
  double gain_band_sigma_px = 4.0;
  // Gaussian sigma of the windows of local detail energy (px).
  double window_sigma_px = 3.0;
  // sRGB level at or above which a channel counts as clipped (saturated).
  double saturation_level = 0.98;
  // Saturated areas grow by this much (px): blur and bloom around them.
  int saturation_grow_px = 1;
  // Share of the event detail energy that is artefact (tau above) when it
  // cannot be measured on the frame (too few pixels of trustworthy RGB).
  double event_error_share = 0.5;
  // Floor of the event detail error variance (log units^2).
  double event_error_floor = 1e-4;
  // Mean linear luminance of a well-exposed frame (18 % gray).
  double target_mean_linear = 0.18;
  // Sigma of the illumination field as a fraction of the image width.
  double illumination_sigma_frac = 0.06;
  // Upper limit of the exposure gain applied to an underexposed frame.
  double max_exposure_gain = 64.0;
  // Upper limit of the fitted event gain g.
  double max_event_gain = 5.0;
  // Event gain when too few pixels have trustworthy RGB detail to fit it:
  // 1 for raw log-intensity event frames.
  double default_event_gain = 1.0;
  bool Check(std::string* error) const;
};

// What the fusion measured on one frame (tests, logs).
struct QualityFusionWeights {
  cv::Mat rgb_weight;  // CV_32F w in [0, 1]: weight of RGB detail
  cv::Mat saturated;   // CV_8U 255 where RGB is clipped (grown)
  // Noise model of the linear RGB luminance: variance = a * level + b.
  double noise_a = 0, noise_b = 0;
  double event_gain = 0;       // g
  bool event_gain_fitted = false;  // gain and error share measured on the frame
  double event_error_share = 0;    // tau
  double rgb_mean_linear = 0;  // mean linear luminance of the valid RGB
  double exposure_gain = 1;    // applied to the output luminance
  double flattening = 0;       // 0..1 strength of the illumination flattening
};

// rgb: CV_32FC3 sRGB in [0, 1] (BGR); events: CV_32F event frame (log units
// when raw, else any affine scale: the gain is fitted); valid: CV_8U or
// empty. Weights of R, G, B for the luminance as in FusionOptions. Returns
// CV_32FC3 sRGB in [0, 1]; `weights` (may be null) receives the measurements.
cv::Mat FuseQuality(const QualityFusionOptions& options, const double weights_rgb[3],
                    const cv::Mat& rgb, const cv::Mat& events, const cv::Mat& valid,
                    QualityFusionWeights* weights = nullptr);

}  // namespace evortho
