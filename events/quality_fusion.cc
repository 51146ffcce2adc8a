#include "events/quality_fusion.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace {

cv::Mat Gauss(const cv::Mat& m, double sigma) {
  cv::Mat out;
  cv::GaussianBlur(m, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  return out;
}

float SrgbToLinear(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}
float LinearToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

// sRGB -> linear through a 4097-entry table (inputs are 8-bit sRGB in practice).
cv::Mat ToLinear(const cv::Mat& srgb) {
  static const std::vector<float> lut = [] {
    std::vector<float> t(4097);
    for (int i = 0; i <= 4096; ++i) t[i] = SrgbToLinear(i / 4096.0f);
    return t;
  }();
  cv::Mat out(srgb.size(), srgb.type());
  const int n = static_cast<int>(srgb.total() * srgb.channels());
  const float* in = srgb.ptr<float>();
  float* o = out.ptr<float>();
  for (int i = 0; i < n; ++i) o[i] = lut[static_cast<int>(std::clamp(in[i], 0.0f, 1.0f) * 4096.0f + 0.5f)];
  return out;
}

// Gaussian of `m` normalised by the Gaussian of `weight` (normalised
// convolution, Knutsson & Westin 1993); where the weight's Gaussian is below
// 0.2 the sigma grows 4x at a time, so holes (saturated areas) are filled from
// their surroundings. A `weight` with no mass gives m's plain mean.
cv::Mat NormalisedBlur(const cv::Mat& m, const cv::Mat& weight, double sigma) {
  cv::Mat out = cv::Mat::zeros(m.size(), CV_32F);
  cv::Mat done = cv::Mat::zeros(m.size(), CV_8U);
  const cv::Mat mw = m.mul(weight);
  const double max_sigma = 2.0 * std::max(m.rows, m.cols);
  for (double s = sigma; s <= max_sigma; s *= 4) {
    const cv::Mat num = Gauss(mw, s), den = Gauss(weight, s);
    for (int y = 0; y < m.rows; ++y) {
      const float* pn = num.ptr<float>(y);
      const float* pd = den.ptr<float>(y);
      float* po = out.ptr<float>(y);
      uint8_t* pk = done.ptr<uint8_t>(y);
      for (int x = 0; x < m.cols; ++x) {
        if (pk[x] || pd[x] < 0.2f) continue;
        po[x] = pn[x] / pd[x];
        pk[x] = 1;
      }
    }
    if (cv::countNonZero(done) == static_cast<int>(m.total())) return out;
  }
  const double wsum = cv::sum(weight)[0];
  const double fill = wsum > 0 ? cv::sum(mw)[0] / wsum : cv::mean(m)[0];
  out.setTo(fill, done == 0);
  return out;
}

// Power of white noise of unit variance that survives G_a*x - G_b*x (a = 0:
// x itself), exact from the filter's impulse response.
double BandNoiseShare(double a, double b) {
  const int r = static_cast<int>(std::ceil(4 * b)) + 2;
  cv::Mat d = cv::Mat::zeros(2 * r + 1, 2 * r + 1, CV_32F);
  d.at<float>(r, r) = 1;
  const cv::Mat h = (a > 0 ? Gauss(d, a) : d) - Gauss(d, b);
  return cv::sum(h.mul(h))[0];
}

// Local variance of the finest band x - G_1*x over a sigma-1.5 window.
cv::Mat FineLocalVariance(const cv::Mat& x) {
  const cv::Mat fine = x - Gauss(x, 1.0);
  return Gauss(fine.mul(fine), 1.5);
}

// The low quantile of FineLocalVariance that white noise of unit variance
// gives (computed once on a fixed-seed noise image): divides a measured
// quantile into a noise variance.
double UnitNoiseQuantile(double quantile) {
  cv::Mat n(192, 192, CV_32F);
  cv::RNG rng(12345);
  rng.fill(n, cv::RNG::NORMAL, 0.0, 1.0);
  cv::Mat v = FineLocalVariance(n)(cv::Rect(8, 8, 176, 176)).clone();
  std::vector<float> s(v.begin<float>(), v.end<float>());
  std::nth_element(s.begin(), s.begin() + size_t(quantile * s.size()), s.end());
  return s[size_t(quantile * s.size())];
}

// Poisson-Gaussian noise model var(Y) = a * mu + b of the linear luminance.
// In 12 bins of local level, the noise variance is the 2nd percentile of the
// local variance of the finest band (texture only adds variance, so the
// flattest windows of a level measure the noise; Immerkaer-style), scaled by
// what white noise gives; then least squares in (level, variance).
void FitNoiseModel(const cv::Mat& y, const cv::Mat& mask, double* a, double* b) {
  *a = 0;
  *b = 0;
  constexpr double kQuantile = 0.02;
  static const double unit = UnitNoiseQuantile(kQuantile);
  const cv::Mat lv = FineLocalVariance(y);
  const cv::Mat mu = Gauss(y, 2.0);
  std::vector<std::pair<float, float>> s;  // (level, local variance)
  for (int r = 0; r < y.rows; ++r) {
    const uint8_t* m = mask.ptr<uint8_t>(r);
    for (int c = 0; c < y.cols; ++c)
      if (m[c]) s.push_back({mu.at<float>(r, c), lv.at<float>(r, c)});
  }
  if (s.size() < 240) return;
  std::sort(s.begin(), s.end());
  const int bins = 12;
  std::vector<double> lv_bin, var;
  for (int k = 0; k < bins; ++k) {
    const size_t i0 = s.size() * k / bins, i1 = s.size() * (k + 1) / bins;
    std::vector<float> d;
    double level = 0;
    for (size_t i = i0; i < i1; ++i) {
      d.push_back(s[i].second);
      level += s[i].first;
    }
    const size_t q = static_cast<size_t>(kQuantile * d.size());
    std::nth_element(d.begin(), d.begin() + q, d.end());
    lv_bin.push_back(level / (i1 - i0));
    var.push_back(d[q] / unit);
  }
  // Least squares var = a * level + b (a, b >= 0), three times, dropping the
  // bins more than 2x above the line: levels that occur only in textured
  // areas.
  std::vector<bool> use(bins, true);
  double fa = 0, fb = 0;
  for (int iter = 0; iter < 3; ++iter) {
    double n = 0, sl = 0, sv = 0, sll = 0, slv = 0;
    for (int k = 0; k < bins; ++k) {
      if (!use[k]) continue;
      n += 1;
      sl += lv_bin[k];
      sv += var[k];
      sll += lv_bin[k] * lv_bin[k];
      slv += lv_bin[k] * var[k];
    }
    const double det = n * sll - sl * sl;
    fa = det > 1e-18 ? (n * slv - sl * sv) / det : 0.0;
    fb = (sv - fa * sl) / n;
    if (fa < 0) {
      fa = 0;
      fb = sv / n;
    } else if (fb < 0) {
      fb = 0;
      fa = sll > 0 ? slv / sll : 0.0;
    }
    int kept = 0;
    for (int k = 0; k < bins; ++k) {
      use[k] = var[k] <= 2 * (fa * lv_bin[k] + fb) + 1e-12;
      kept += use[k];
    }
    if (kept < 3) break;
  }
  *a = fa;
  *b = fb;
}

// log(G_s*x) with the Gaussian normalised separately on each side of the
// saturation boundary (s = 0: log x): inside glare the event frame is offset
// by the log of the glare, which must not leak across.
cv::Mat LogBlurBySide(const cv::Mat& x, const cv::Mat& valid01, const cv::Mat& sat01, double s) {
  cv::Mat b = x;
  if (s > 0) {
    b = NormalisedBlur(x, valid01.mul(1.0 - sat01), s);
    if (cv::countNonZero(sat01) > 0)
      b = b.mul(1.0 - sat01) + NormalisedBlur(x, valid01.mul(sat01), s).mul(sat01);
  }
  cv::Mat out;
  cv::log(cv::max(b, 1e-12), out);
  return out;
}

// Least squares gain g of the RGB log detail on the event detail in the band
// G_s - G_2s, s = gain_band_sigma_px (coarse: blur and noise hurt it least),
// over pixels weighted by the confidence of RGB detail there, and the share
// of the event band energy that g*E does not explain (tau). Not fitted (the
// options' defaults) when the confident pixels are fewer than 2 % of the
// image.
struct EventFit {
  double gain = 1, error_share = 0.5;
  bool fitted = false;
};
EventFit FitEvents(const cv::Mat& log_y, const cv::Mat& e, const cv::Mat& conf,
                   const cv::Mat& n2, const QualityFusionOptions& o) {
  const double s = o.gain_band_sigma_px;
  const cv::Mat bp_r = Gauss(log_y, s) - Gauss(log_y, 2 * s);
  const cv::Mat bp_e = Gauss(e, s) - Gauss(e, 2 * s);
  const double w = cv::sum(conf)[0];
  const double see = cv::sum(conf.mul(bp_e.mul(bp_e)))[0];
  const double sre = cv::sum(conf.mul(bp_r.mul(bp_e)))[0];
  const double srr = cv::sum(conf.mul(bp_r.mul(bp_r)))[0];
  EventFit f;
  f.gain = o.default_event_gain;
  f.error_share = o.event_error_share;
  if (w < 0.02 * conf.total() || see < 1e-12) return f;
  f.fitted = true;
  f.gain = std::clamp(sre / see, 0.0, o.max_event_gain);
  // Residual energy of the band beyond the RGB noise in it (n2: per pixel).
  const double resid =
      srr - 2 * f.gain * sre + f.gain * f.gain * see - cv::sum(conf.mul(n2))[0];
  const double energy = f.gain * f.gain * see;
  f.error_share = energy > 1e-12 ? std::clamp(resid / energy, 0.05, 0.95) : o.event_error_share;
  return f;
}

// Wide normalised Gaussian of log B at 1/8 resolution: the illumination field.
cv::Mat IlluminationField(const cv::Mat& log_b, const cv::Mat& w01, double sigma_px) {
  const cv::Size small(std::max(1, log_b.cols / 8), std::max(1, log_b.rows / 8));
  cv::Mat ls, ws;
  cv::resize(log_b.mul(w01), ls, small, 0, 0, cv::INTER_AREA);
  cv::resize(w01, ws, small, 0, 0, cv::INTER_AREA);
  const cv::Mat field_small = NormalisedBlur(ls / cv::max(ws, 1e-6), ws, std::max(0.5, sigma_px / 8));
  cv::Mat field;
  cv::resize(field_small, field, log_b.size(), 0, 0, cv::INTER_LINEAR);
  return field;
}

}  // namespace

bool QualityFusionOptions::Check(std::string* error) const {
  if (levels < 1 || levels > 8 || !(detail_sigma_px > 0) || !(window_sigma_px > 0) || !(illumination_sigma_frac > 0) ||
      !(gain_band_sigma_px > 0)) {
    *error = "quality fusion: levels must be in [1, 8], sigmas > 0";
    return false;
  }
  if (!(saturation_level > 0 && saturation_level <= 1) || saturation_grow_px < 0) {
    *error = "quality fusion: saturation_level must be in (0, 1], saturation_grow_px >= 0";
    return false;
  }
  if (!(event_error_share > 0 && event_error_share < 1) || !(event_error_floor > 0)) {
    *error = "quality fusion: event_error_share must be in (0, 1), event_error_floor > 0";
    return false;
  }
  if (!(target_mean_linear > 0 && target_mean_linear < 1) || !(max_exposure_gain >= 1) ||
      !(max_event_gain > 0) || !(default_event_gain >= 0)) {
    *error =
        "quality fusion: target_mean_linear in (0, 1), max_exposure_gain >= 1, "
        "max_event_gain > 0, default_event_gain >= 0";
    return false;
  }
  return true;
}

namespace {

// One band of the log-Laplacian decomposition: between the Gaussians of
// sigma lo (0 = the image) and hi.
struct Band {
  double lo = 0, hi = 0;
  cv::Mat rgb, events, weight;  // log detail of RGB, of g*E; RGB weight
};

// Inverse-variance RGB weight of one band (header comment), with the event
// gain and error share measured one band coarser (blur hurts it least).
void WeighBand(const QualityFusionOptions& o, const cv::Mat& base, const cv::Mat& good01,
               double noise_a, double noise_b, double window_px, const EventFit& fit,
               Band* b) {
  cv::Mat n2 = (base * noise_a + noise_b) * BandNoiseShare(b->lo, b->hi);
  cv::divide(n2, base.mul(base), n2);
  const cv::Mat e_rgb = Gauss(b->rgb.mul(b->rgb), window_px);
  const cv::Mat s_rgb = cv::max(e_rgb - n2, 0.0);
  const cv::Mat e_ev = Gauss(b->events.mul(b->events), window_px);
  const double tau = fit.error_share;
  const cv::Mat v_rgb = n2 + cv::max(e_ev * (1.0 - tau) - s_rgb, 0.0);
  const cv::Mat v_ev = e_ev * tau + o.event_error_floor;
  cv::divide(v_ev, v_rgb + v_ev, b->weight);
  b->weight = b->weight.mul(good01);
}

}  // namespace

cv::Mat FuseQuality(const QualityFusionOptions& o, const double wk[3], const cv::Mat& rgb,
                    const cv::Mat& events, const cv::Mat& valid, QualityFusionWeights* weights) {
  std::string error;
  if (!o.Check(&error)) throw Error(error);
  if (rgb.empty() || rgb.type() != CV_32FC3 || events.type() != CV_32F ||
      events.size() != rgb.size() || (!valid.empty() && valid.size() != rgb.size())) {
    throw Error("fusion quality: needs CV_32FC3 rgb and CV_32F events of equal size");
  }
  QualityFusionWeights local;
  QualityFusionWeights& q = weights ? *weights : local;
  const cv::Mat valid8 = valid.empty() ? cv::Mat(rgb.size(), CV_8U, cv::Scalar(255)) : valid;
  cv::Mat valid01;
  cv::Mat(valid8 > 0).convertTo(valid01, CV_32F, 1.0 / 255.0);

  // Linear channels and luminance; clipped pixels.
  std::vector<cv::Mat> lin;
  cv::split(ToLinear(rgb), lin);  // B, G, R
  const cv::Mat y = lin[2] * wk[0] + lin[1] * wk[1] + lin[0] * wk[2];
  std::vector<cv::Mat> srgb;
  cv::split(rgb, srgb);
  cv::Mat sat8 = cv::max(cv::max(srgb[0], srgb[1]), srgb[2]) >= o.saturation_level;
  if (o.saturation_grow_px > 0)
    cv::dilate(sat8, sat8, cv::Mat(), cv::Point(-1, -1), o.saturation_grow_px);
  sat8 &= (valid8 > 0);
  q.saturated = sat8;
  cv::Mat sat01;
  sat8.convertTo(sat01, CV_32F, 1.0 / 255.0);
  const cv::Mat good01 = valid01.mul(1.0 - sat01);
  q.rgb_mean_linear = cv::mean(y, valid8)[0];
  FitNoiseModel(y, cv::Mat(good01 > 0.5), &q.noise_a, &q.noise_b);

  // Log-Laplacian bands of RGB (normalised over unclipped pixels, so the
  // coarser levels fill saturated areas) and of the event frame.
  const int levels = o.levels;
  std::vector<cv::Mat> log_rgb(levels + 1);  // log G_s Y, s = 0, s0, 2 s0, ...
  std::vector<cv::Mat> rgb_blur(levels + 1);
  std::vector<double> sig(levels + 1, 0.0);
  for (int k = 0; k <= levels; ++k) {
    sig[k] = k == 0 ? 0.0 : o.detail_sigma_px * std::pow(2.0, k - 1);
    rgb_blur[k] = k == 0 ? y : NormalisedBlur(y, good01, sig[k]);
    cv::log(cv::max(rgb_blur[k], 1e-4), log_rgb[k]);
  }
  const cv::Mat base = cv::max(rgb_blur[1], 1e-4);
  cv::Mat conf;  // confidence of RGB detail against its noise, for the fits
  {
    cv::Mat n2 = (base * q.noise_a + q.noise_b) * BandNoiseShare(0, sig[1]);
    cv::divide(n2, base.mul(base), n2);
    const cv::Mat d = log_rgb[0] - log_rgb[1];
    const cv::Mat e = Gauss(d.mul(d), o.window_sigma_px);
    cv::divide(cv::max(e - n2, 0.0), cv::max(e, 1e-12), conf);
    conf = conf.mul(good01);
  }
  cv::Mat n2_fit = (base * q.noise_a + q.noise_b) *
                   BandNoiseShare(o.gain_band_sigma_px, 2 * o.gain_band_sigma_px);
  cv::divide(n2_fit, base.mul(base), n2_fit);
  const EventFit fit = FitEvents(log_rgb[0], events, conf, n2_fit, o);
  q.event_gain = fit.gain;
  q.event_gain_fitted = fit.fitted;
  q.event_error_share = fit.error_share;
  cv::Mat x;
  cv::exp(cv::min(cv::max(events * fit.gain, -10.0), 10.0), x);
  std::vector<cv::Mat> log_ev(levels + 1);
  for (int k = 0; k <= levels; ++k) log_ev[k] = LogBlurBySide(x, valid01, sat01, sig[k]);

  std::vector<Band> bands(levels);
  cv::Mat log_out = log_rgb[levels].clone();
  for (int k = 0; k < levels; ++k) {
    Band& b = bands[k];
    b.lo = sig[k];
    b.hi = sig[k + 1];
    b.rgb = cv::min(cv::max(log_rgb[k] - log_rgb[k + 1], -3.0), 3.0);
    b.events = (log_ev[k] - log_ev[k + 1]).mul(valid01);
    WeighBand(o, cv::max(rgb_blur[k + 1], 1e-4), good01, q.noise_a, q.noise_b,
              o.window_sigma_px * std::pow(2.0, k), fit, &b);
    log_out += b.weight.mul(b.rgb) + (1.0 - b.weight).mul(b.events);
  }
  q.rgb_weight = bands[0].weight;

  // Underexposed frames: flatten the illumination, then expose to the target.
  const double under = std::log2(o.target_mean_linear / std::max(q.rgb_mean_linear, 1e-9));
  const double t = std::clamp(under - 1.0, 0.0, 1.0);
  q.flattening = t;
  if (t > 0) {
    const cv::Mat field =
        IlluminationField(log_rgb[levels], good01, o.illumination_sigma_frac * rgb.cols);
    log_out -= (field - cv::mean(field, valid8)[0]) * t;
  }
  cv::Mat lum;
  cv::exp(log_out, lum);
  const double out_mean = cv::mean(lum, valid8)[0];
  const double full_gain =
      std::clamp(o.target_mean_linear / std::max(out_mean, 1e-9), 1.0, o.max_exposure_gain);
  q.exposure_gain = std::pow(full_gain, t);
  lum *= q.exposure_gain;

  // Colour from RGB: the chroma of the finest level whose RGB detail is used,
  // blended from the coarsest level down (filled across saturated areas).
  std::vector<cv::Mat> out(3);
  for (int c = 0; c < 3; ++c) {
    cv::Mat chroma;
    cv::divide(NormalisedBlur(lin[c], good01, sig[levels]), cv::max(rgb_blur[levels], 1e-4),
               chroma);
    for (int k = levels - 1; k >= 0; --k) {
      cv::Mat ck;
      cv::divide(k == 0 ? lin[c] : NormalisedBlur(lin[c], good01, sig[k]),
                 cv::max(rgb_blur[k], 1e-4), ck);
      chroma = bands[k].weight.mul(ck) + (1.0 - bands[k].weight).mul(chroma);
    }
    const cv::Mat lin_out = lum.mul(chroma);
    out[c] = cv::Mat(lin_out.size(), CV_32F);
    for (int r = 0; r < lin_out.rows; ++r) {
      const float* pi = lin_out.ptr<float>(r);
      const uint8_t* pv = valid8.ptr<uint8_t>(r);
      float* po = out[c].ptr<float>(r);
      for (int i = 0; i < lin_out.cols; ++i) po[i] = pv[i] ? LinearToSrgb(pi[i]) : 0.0f;
    }
  }
  LogDebug("fusion", Str() << "quality: noise a " << q.noise_a << " b " << q.noise_b
                           << ", event gain " << q.event_gain << " tau " << fit.error_share
                           << (q.event_gain_fitted ? " (fitted)" : " (default)") << ", mean "
                           << q.rgb_mean_linear << ", exposure gain " << q.exposure_gain
                           << ", flattening " << t << ", saturated " << cv::countNonZero(sat8));
  cv::Mat merged;
  cv::merge(out, merged);
  return merged;
}

}  // namespace evortho
