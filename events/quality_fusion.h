// Quality-weighted fusion of RGB and an event frame (issue 19, item 3): per
// pixel, the weight of each input follows its measured error.
//
// The luminance is fused in the log domain (events measure log intensity):
//   log Y' = log B + w D_rgb + (1 - w) g D_ev
// with B the RGB base (a Gaussian low-pass of the linear luminance, filled
// from the neighbourhood where RGB is saturated), D_rgb = log Y - log B and
// D_ev = E - G*E the detail of RGB and of the event frame at the same cut, g
// the event gain fitted where RGB detail is trustworthy, and
//   w = v_ev / (v_rgb + v_ev)         (inverse-variance weights)
// from the error variances of the two detail estimates:
//   v_rgb = n^2(mu)                    RGB noise (Poisson-Gaussian model
//                                      fitted to the image itself)
//         + max(0, (1 - tau) e_ev - s_rgb)   detail the events see and RGB
//                                      lacks (blur)
//         = infinite where RGB is saturated
//   v_ev  = tau e_ev + v0              a fixed share of the event detail
//                                      energy is artefact
// (s_rgb = local RGB detail energy minus its noise, e_ev = local energy of
// g D_ev; g and tau are measured on the frame in a coarser band where RGB is
// trustworthy, else defaults). Colour comes from RGB: the chroma X_k / Y where w = 1, the chroma
// of the low-passed RGB where events take over. When the RGB frame is
// underexposed (its mean below target_mean_linear / 2, the knee), its
// illumination field is flattened and the result brought to the target mean,
// both in full from 4x underexposure: by night RGB is reflectance times lamp
// pools, which events hardly see.
#pragma once

#include <string>

#include <opencv2/core.hpp>

namespace evortho {

struct QualityFusionOptions {
  // Gaussian sigma of the base / detail split (px).
  double detail_sigma_px = 2.0;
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
  double illumination_sigma_frac = 0.15;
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
