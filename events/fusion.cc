#include "events/fusion.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace {

constexpr float kEps = 1e-6f;

void CheckInputs(const cv::Mat& rgb, const cv::Mat& pan, const char* method) {
  if (rgb.empty() || pan.empty() || rgb.type() != CV_32FC3 || pan.type() != CV_32F ||
      rgb.size() != pan.size()) {
    throw Error(Str() << "fusion " << method
                      << ": needs CV_32FC3 rgb and CV_32F pan of equal size");
  }
}

cv::Mat Blur(const cv::Mat& m, double sigma) {
  if (sigma <= 0) return m.clone();
  cv::Mat out;
  cv::GaussianBlur(m, out, cv::Size(0, 0), sigma, sigma, cv::BORDER_REFLECT);
  return out;
}

cv::Mat Clamp01(cv::Mat m) {
  cv::min(cv::max(m, 0.0), 1.0, m);
  return m;
}

// Mean, and covariance with b, over mask pixels (all when mask is empty).
struct Moments {
  double mean_a = 0, mean_b = 0, var_a = 0, var_b = 0, cov = 0;
};
Moments ComputeMoments(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  size_t n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const float* pa = a.ptr<float>(y);
    const float* pb = b.ptr<float>(y);
    const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < a.cols; ++x) {
      if (m && !m[x]) continue;
      sa += pa[x];
      sb += pb[x];
      saa += double(pa[x]) * pa[x];
      sbb += double(pb[x]) * pb[x];
      sab += double(pa[x]) * pb[x];
      ++n;
    }
  }
  Moments mo;
  if (n == 0) return mo;
  mo.mean_a = sa / n;
  mo.mean_b = sb / n;
  mo.var_a = std::max(0.0, saa / n - mo.mean_a * mo.mean_a);
  mo.var_b = std::max(0.0, sbb / n - mo.mean_b * mo.mean_b);
  mo.cov = sab / n - mo.mean_a * mo.mean_b;
  return mo;
}

// p with the mean and standard deviation of `ref`.
cv::Mat MatchMoments(const cv::Mat& p, const cv::Mat& ref, const cv::Mat& mask) {
  const Moments m = ComputeMoments(p, ref, mask);
  const double scale = m.var_a > 1e-12 ? std::sqrt(m.var_b / m.var_a) : 0.0;
  cv::Mat out;
  p.convertTo(out, CV_32F, scale, m.mean_b - scale * m.mean_a);
  return out;
}

std::vector<cv::Mat> Split(const cv::Mat& rgb) {
  std::vector<cv::Mat> ch;
  cv::split(rgb, ch);
  return ch;
}

// mean(L) / L for the illumination L = exp(G_sigma * log Y), the Gaussian
// normalised over valid pixels, computed at 1/8 resolution (sigma is large).
cv::Mat IlluminationGain(const cv::Mat& y, const cv::Mat& valid, double sigma_px) {
  cv::Mat mask;
  if (valid.empty())
    mask = cv::Mat(y.size(), CV_32F, cv::Scalar(1));
  else
    valid.convertTo(mask, CV_32F, 1.0 / 255.0);
  cv::Mat log_y;
  cv::log(cv::max(y, 1e-3), log_y);
  const double f = 8.0;
  const cv::Size small(std::max(1, static_cast<int>(y.cols / f)),
                       std::max(1, static_cast<int>(y.rows / f)));
  cv::Mat ls, ms;
  cv::resize(log_y.mul(mask), ls, small, 0, 0, cv::INTER_AREA);
  cv::resize(mask, ms, small, 0, 0, cv::INTER_AREA);
  const double s = std::max(0.5, sigma_px / f);
  cv::GaussianBlur(ls, ls, cv::Size(0, 0), s, s, cv::BORDER_REFLECT);
  cv::GaussianBlur(ms, ms, cv::Size(0, 0), s, s, cv::BORDER_REFLECT);
  cv::Mat log_l;
  cv::divide(ls, cv::max(ms, 1e-6), log_l);
  cv::resize(log_l, log_l, y.size(), 0, 0, cv::INTER_LINEAR);
  const double mean_log = cv::mean(log_l, valid.empty() ? cv::noArray() : valid)[0];
  cv::Mat gain;
  cv::exp(mean_log - log_l, gain);
  return gain;
}

}  // namespace

bool FusionOptions::Check(std::string* error) const {
  const double s = weights_rgb[0] + weights_rgb[1] + weights_rgb[2];
  if (std::abs(s - 1.0) > 1e-6 || weights_rgb[0] < 0 || weights_rgb[1] < 0 || weights_rgb[2] < 0) {
    *error = "weights_rgb must be >= 0 and sum to 1";
    return false;
  }
  if (!(lowpass_sigma_px >= 0) || !(night.base_sigma_px > 0) || !(night.local_sigma_px > 0) ||
      !(night.max_gain > 0)) {
    *error = "lowpass_sigma_px must be >= 0; night sigmas and max_gain > 0";
    return false;
  }
  return true;
}

const std::vector<std::string>& FusionMethodNames() {
  static const std::vector<std::string> names = {"brovey", "esri", "mean", "gsa", "glp", "night"};
  return names;
}

cv::Mat Intensity(const cv::Mat& rgb, const std::array<double, 3>& w) {
  const std::vector<cv::Mat> ch = Split(rgb);  // B, G, R
  cv::Mat out = ch[2] * w[0] + ch[1] * w[1] + ch[0] * w[2];
  return out;
}

cv::Mat FuseBrovey(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan) {
  CheckInputs(rgb, pan, "brovey");
  const cv::Mat w = Intensity(rgb, o.weights_rgb);
  cv::Mat ratio;
  cv::divide(pan, cv::max(w, kEps), ratio);
  std::vector<cv::Mat> ch = Split(rgb);
  for (cv::Mat& c : ch) c = c.mul(ratio);
  cv::Mat out;
  cv::merge(ch, out);
  return Clamp01(out);
}

cv::Mat FuseEsri(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan) {
  CheckInputs(rgb, pan, "esri");
  const cv::Mat d = pan - Intensity(rgb, o.weights_rgb);
  std::vector<cv::Mat> ch = Split(rgb);
  for (cv::Mat& c : ch) c = c + d;
  cv::Mat out;
  cv::merge(ch, out);
  return Clamp01(out);
}

cv::Mat FuseMean(const cv::Mat& rgb, const cv::Mat& pan) {
  CheckInputs(rgb, pan, "mean");
  std::vector<cv::Mat> ch = Split(rgb);
  for (cv::Mat& c : ch) c = (c + pan) * 0.5;
  cv::Mat out;
  cv::merge(ch, out);
  return Clamp01(out);
}

cv::Mat FuseGsa(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan,
                const cv::Mat& valid) {
  CheckInputs(rgb, pan, "gsa");
  const std::vector<cv::Mat> ch = Split(rgb);
  const cv::Mat pan_low = Blur(pan, o.lowpass_sigma_px);
  // Least squares pan_low ~ sum a_k X_k + b (normal equations, 4x4).
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (int y = 0; y < rgb.rows; ++y) {
    const float* p0 = ch[0].ptr<float>(y);
    const float* p1 = ch[1].ptr<float>(y);
    const float* p2 = ch[2].ptr<float>(y);
    const float* pl = pan_low.ptr<float>(y);
    const uint8_t* m = valid.empty() ? nullptr : valid.ptr<uint8_t>(y);
    for (int x = 0; x < rgb.cols; ++x) {
      if (m && !m[x]) continue;
      const Eigen::Vector4d a(p0[x], p1[x], p2[x], 1.0);
      ata += a * a.transpose();
      atb += a * pl[x];
    }
  }
  // Small ridge term keeps the fit defined for constant or collinear bands.
  ata.diagonal().head<3>().array() += 1e-9 * (ata.trace() + 1.0);
  const Eigen::Vector4d coef = ata.ldlt().solve(atb);
  cv::Mat intensity = ch[0] * coef[0] + ch[1] * coef[1] + ch[2] * coef[2] + coef[3];
  const cv::Mat pan_matched = MatchMoments(pan, intensity, valid);
  const cv::Mat detail = pan_matched - intensity;
  std::vector<cv::Mat> out_ch(3);
  for (int k = 0; k < 3; ++k) {
    const Moments m = ComputeMoments(ch[k], intensity, valid);
    const double g = m.var_b > 1e-12 ? m.cov / m.var_b : 1.0;
    out_ch[k] = ch[k] + detail * g;
  }
  cv::Mat out;
  cv::merge(out_ch, out);
  return Clamp01(out);
}

cv::Mat FuseGlp(const FusionOptions& o, const cv::Mat& rgb, const cv::Mat& pan,
                const cv::Mat& valid) {
  CheckInputs(rgb, pan, "glp");
  const std::vector<cv::Mat> ch = Split(rgb);
  const cv::Mat w = Intensity(rgb, o.weights_rgb);
  const cv::Mat pan_matched = MatchMoments(pan, w, valid);
  const cv::Mat detail = pan_matched - Blur(pan_matched, o.lowpass_sigma_px);
  // RGB and P have the same sampling here, so the RGB's own (noisy) band
  // above the cut is replaced by the event detail rather than added to.
  std::vector<cv::Mat> out_ch(3);
  for (int k = 0; k < 3; ++k) {
    const Moments m = ComputeMoments(ch[k], w, valid);
    const double g = m.var_b > 1e-12 ? m.cov / m.var_b : 1.0;
    out_ch[k] = Blur(ch[k], o.lowpass_sigma_px) + detail * g;
  }
  cv::Mat out;
  cv::merge(out_ch, out);
  return Clamp01(out);
}

cv::Mat FuseNight(const FusionOptions& o, const FusionInputs& in) {
  CheckInputs(in.rgb, in.pan, "night");
  const NightFusionOptions& no = o.night;
  // Event log detail: the raw estimate if given, else the normalised frame.
  cv::Mat ev = in.log_events.empty() ? in.pan : in.log_events;
  if (ev.type() != CV_32F || ev.size() != in.rgb.size()) {
    throw Error("fusion night: log_events must be CV_32F of the rgb size");
  }
  const std::vector<cv::Mat> ch = Split(in.rgb);
  const cv::Mat y = Intensity(in.rgb, o.weights_rgb);
  const double sb = no.base_sigma_px;
  // Noise of the RGB intensity from the finest detail band (robust MAD). The
  // band y - G_1*y of white noise has sd ~0.65 n for sigma 1 (factor below).
  const cv::Mat fine = y - Blur(y, 1.0);
  std::vector<float> absd;
  absd.reserve(fine.total());
  for (int r = 0; r < fine.rows; ++r) {
    const float* f = fine.ptr<float>(r);
    const uint8_t* m = in.valid.empty() ? nullptr : in.valid.ptr<uint8_t>(r);
    for (int x = 0; x < fine.cols; ++x) {
      if (!m || m[x]) absd.push_back(std::abs(f[x]));
    }
  }
  double noise_sd = 0;
  if (!absd.empty()) {
    std::nth_element(absd.begin(), absd.begin() + absd.size() / 2, absd.end());
    noise_sd = 1.4826 * absd[absd.size() / 2] / 0.65;
  }
  // Base / detail split of RGB, and the detail's Wiener confidence.
  std::vector<cv::Mat> base(3), detail(3);
  for (int k = 0; k < 3; ++k) {
    base[k] = Blur(ch[k], sb);
    detail[k] = ch[k] - base[k];
  }
  const cv::Mat y_detail = y - Blur(y, sb);
  const cv::Mat local_var = Blur(y_detail.mul(y_detail), no.local_sigma_px);
  // The band y - G_sb*y keeps about (1 - 1/(4 pi sb^2)) of white-noise power.
  const double n2 = noise_sd * noise_sd * 0.65 * 0.65 * (1.0 - 1.0 / (4.0 * 3.14159265 * sb * sb)) /
                    (1.0 - 1.0 / (4.0 * 3.14159265));
  cv::Mat conf_rgb;
  cv::max(local_var - n2, 0.0, conf_rgb);
  cv::divide(conf_rgb, cv::max(local_var, 1e-12), conf_rgb);
  // Event detail at the same cut, and its gain from a coarser band where the
  // denoised RGB is reliable: least squares of bp(log Y) on bp(E).
  const cv::Mat ev_detail = ev - Blur(ev, sb);
  cv::Mat log_y;
  cv::log(cv::max(y, 1e-4), log_y);
  const cv::Mat bp_y = Blur(log_y, sb) - Blur(log_y, 2 * sb);
  const cv::Mat bp_e = Blur(ev, sb) - Blur(ev, 2 * sb);
  const Moments m = ComputeMoments(bp_e, bp_y, in.valid);
  double gain = m.var_a > 1e-12 ? m.cov / (m.var_a + m.mean_a * m.mean_a) : 0.0;
  gain = std::clamp(gain, 0.0, no.max_gain);
  cv::Mat act_w(in.rgb.size(), CV_32F, cv::Scalar(1));
  if (!in.activity.empty() && no.activity_half_events > 0) {
    const cv::Mat a = Blur(in.activity, no.local_sigma_px);
    cv::divide(a, a + no.activity_half_events, act_w);
  }
  cv::Mat ev_weight = (1.0 - conf_rgb).mul(act_w);
  cv::Mat factor;
  cv::exp(ev_weight.mul(ev_detail) * gain, factor);
  std::vector<cv::Mat> out_ch(3);
  for (int k = 0; k < 3; ++k) {
    out_ch[k] = base[k].mul(factor) + conf_rgb.mul(detail[k]);
  }
  if (no.illumination_sigma_frac > 0) {
    const cv::Mat flat = IlluminationGain(y, in.valid, no.illumination_sigma_frac * y.cols);
    for (cv::Mat& c : out_ch) c = c.mul(flat);
  }
  LogDebug("fusion", Str() << "night: rgb noise sd " << noise_sd << ", event gain " << gain);
  cv::Mat out;
  cv::merge(out_ch, out);
  return Clamp01(out);
}

cv::Mat Fuse(const std::string& method, const FusionOptions& options, const FusionInputs& in) {
  std::string error;
  if (!options.Check(&error)) throw Error("fusion options: " + error);
  if (method == "brovey") return FuseBrovey(options, in.rgb, in.pan);
  if (method == "esri") return FuseEsri(options, in.rgb, in.pan);
  if (method == "mean") return FuseMean(in.rgb, in.pan);
  if (method == "gsa") return FuseGsa(options, in.rgb, in.pan, in.valid);
  if (method == "glp") return FuseGlp(options, in.rgb, in.pan, in.valid);
  if (method == "night") return FuseNight(options, in);
  throw Error("unknown fusion method '" + method + "' (brovey, esri, mean, gsa, glp, night)", "",
              "--fusion");
}

}  // namespace evortho
