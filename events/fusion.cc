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

}  // namespace

bool FusionOptions::Check(std::string* error) const {
  const double s = weights_rgb[0] + weights_rgb[1] + weights_rgb[2];
  if (std::abs(s - 1.0) > 1e-6 || weights_rgb[0] < 0 || weights_rgb[1] < 0 || weights_rgb[2] < 0) {
    *error = "weights_rgb must be >= 0 and sum to 1";
    return false;
  }
  if (!(lowpass_sigma_px >= 0)) {
    *error = "lowpass_sigma_px must be >= 0";
    return false;
  }
  return quality.Check(error);
}

std::string UnknownFusionMethodMessage(const std::string& method) {
  std::string list;
  for (const std::string& n : FusionMethodNames()) list += (list.empty() ? "" : ", ") + n;
  if (method == "night")
    return "fusion method 'night' was removed (its event term contributed nothing); use 'quality' "
           "(known: " + list + ")";
  return "unknown fusion method '" + method + "' (known: " + list + ")";
}

const std::vector<std::string>& FusionMethodNames() {
  static const std::vector<std::string> names = {"brovey", "esri", "mean", "gsa", "glp", "quality"};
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

cv::Mat Fuse(const std::string& method, const FusionOptions& options, const FusionInputs& in) {
  std::string error;
  if (!options.Check(&error)) throw Error("fusion options: " + error);
  if (method == "brovey") return FuseBrovey(options, in.rgb, in.pan);
  if (method == "esri") return FuseEsri(options, in.rgb, in.pan);
  if (method == "mean") return FuseMean(in.rgb, in.pan);
  if (method == "gsa") return FuseGsa(options, in.rgb, in.pan, in.valid);
  if (method == "glp") return FuseGlp(options, in.rgb, in.pan, in.valid);
  if (method == "quality") {
    CheckInputs(in.rgb, in.pan, "quality");
    return FuseQuality(options.quality, options.weights_rgb.data(), in.rgb,
                       in.log_events.empty() ? in.pan : in.log_events, in.valid);
  }
  throw Error(UnknownFusionMethodMessage(method), "", "--fusion");
}

}  // namespace evortho
