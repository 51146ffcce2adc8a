#include "io/bayer.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {

const char* BayerPatternName(BayerPattern pattern) {
  switch (pattern) {
    case BayerPattern::kRGGB:
      return "RGGB";
    case BayerPattern::kBGGR:
      return "BGGR";
    case BayerPattern::kGRBG:
      return "GRBG";
    case BayerPattern::kGBRG:
      return "GBRG";
    case BayerPattern::kNone:
      break;
  }
  return "none";
}

int OpenCvBayerToBgrCode(BayerPattern pattern, bool edge_aware) {
  // OpenCV names the pattern by the second row's middle pair (see bayer.h).
  switch (pattern) {
    case BayerPattern::kRGGB:
      return edge_aware ? cv::COLOR_BayerBG2BGR_EA : cv::COLOR_BayerBG2BGR;
    case BayerPattern::kBGGR:
      return edge_aware ? cv::COLOR_BayerRG2BGR_EA : cv::COLOR_BayerRG2BGR;
    case BayerPattern::kGRBG:
      return edge_aware ? cv::COLOR_BayerGB2BGR_EA : cv::COLOR_BayerGB2BGR;
    case BayerPattern::kGBRG:
      return edge_aware ? cv::COLOR_BayerGR2BGR_EA : cv::COLOR_BayerGR2BGR;
    case BayerPattern::kNone:
      break;
  }
  return -1;
}

cv::Mat Demosaic(const cv::Mat& mosaic, BayerPattern pattern) {
  if (mosaic.channels() != 1 || (mosaic.depth() != CV_8U && mosaic.depth() != CV_16U)) {
    throw Error("demosaic needs a single-channel 8- or 16-bit frame, got " +
                std::to_string(mosaic.channels()) + " channel(s) of depth " +
                std::to_string(mosaic.depth()));
  }
  if (mosaic.rows < 2 || mosaic.cols < 2) throw Error("demosaic needs a frame of at least 2x2");
  cv::Mat bgr;
  if (pattern == BayerPattern::kNone) {
    cv::cvtColor(mosaic, bgr, cv::COLOR_GRAY2BGR);
  } else {
    cv::cvtColor(mosaic, bgr, OpenCvBayerToBgrCode(pattern, /*edge_aware=*/true));
  }
  return bgr;
}

bool BayerDetectionOptions::Check(std::string* error) const {
  if (!(min_carrier_cosine > 0 && min_carrier_cosine <= 1)) {
    *error = "min_carrier_cosine must be in (0, 1]";
    return false;
  }
  if (!(min_rb_chroma_rel >= 0) || !std::isfinite(min_rb_chroma_rel)) {
    *error = "min_rb_chroma_rel must be >= 0";
    return false;
  }
  if (!(min_detail_correlation_diff >= 0 && min_detail_correlation_diff <= 2)) {
    *error = "min_detail_correlation_diff must be in [0, 2]";
    return false;
  }
  return true;
}

namespace {

// Low-pass used after demodulation: binomial 5 (a 4th-order zero at Nyquist,
// so constant, linear and quadratic luminance do not leak into a carrier)
// then an 8x8 box to average the chroma estimate over a small area.
cv::Mat LowPass(const cv::Mat& f) {
  static const cv::Mat k = (cv::Mat_<float>(5, 1) << 1, 4, 6, 4, 1) / 16.0f;
  cv::Mat out;
  cv::sepFilter2D(f, out, CV_32F, k, k, cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
  cv::blur(out, out, cv::Size(8, 8), cv::Point(-1, -1), cv::BORDER_REFLECT_101);
  return out;
}

// Phase (a, b) as a half-resolution float image.
cv::Mat Phase(const cv::Mat& f, int a, int b) {
  cv::Mat p(f.rows / 2, f.cols / 2, CV_32F);
  for (int i = 0; i < p.rows; ++i) {
    const float* src = f.ptr<float>(2 * i + a);
    float* dst = p.ptr<float>(i);
    for (int j = 0; j < p.cols; ++j) dst[j] = src[2 * j + b];
  }
  return p;
}

// Correlation of the high-pass parts (detail) of two phase images.
double DetailCorrelation(const cv::Mat& x, const cv::Mat& y) {
  cv::Mat bx, by;
  cv::GaussianBlur(x, bx, cv::Size(0, 0), 1.0);
  cv::GaussianBlur(y, by, cv::Size(0, 0), 1.0);
  const cv::Rect in(4, 4, x.cols - 8, x.rows - 8);
  const cv::Mat hx = (x - bx)(in), hy = (y - by)(in);
  const double xx = hx.dot(hx), yy = hy.dot(hy);
  return (xx > 0 && yy > 0) ? hx.dot(hy) / std::sqrt(xx * yy) : 0;
}

struct Carriers {
  double cos23 = 0;    // cosine of the (pi,0) and (0,pi) carriers
  double rms23 = 0;    // their RMS
  double rms1 = 0;     // RMS of the (pi,pi) carrier
  double lum_std = 0;  // std of the low-passed luminance
};

Carriers MeasureCarriers(const cv::Mat& f) {
  cv::Mat d1(f.size(), CV_32F), d2(f.size(), CV_32F), d3(f.size(), CV_32F);
  for (int i = 0; i < f.rows; ++i) {
    const float* m = f.ptr<float>(i);
    float* p1 = d1.ptr<float>(i);
    float* p2 = d2.ptr<float>(i);
    float* p3 = d3.ptr<float>(i);
    const float si = (i & 1) ? -1.0f : 1.0f;
    for (int j = 0; j < f.cols; ++j) {
      const float sj = (j & 1) ? -1.0f : 1.0f;
      p1[j] = m[j] * si * sj;
      p2[j] = m[j] * si;
      p3[j] = m[j] * sj;
    }
  }
  // Interior only: the filters' support (2 + 4 px) plus margin.
  const int b = 8;
  const cv::Rect in(b, b, f.cols - 2 * b, f.rows - 2 * b);
  const cv::Mat c1 = LowPass(d1)(in), c2 = LowPass(d2)(in), c3 = LowPass(d3)(in);
  const cv::Mat lum = LowPass(f)(in);
  Carriers c;
  const double s22 = c2.dot(c2), s33 = c3.dot(c3), s23 = c2.dot(c3);
  const double n = double(in.area());
  c.cos23 = (s22 > 0 && s33 > 0) ? s23 / std::sqrt(s22 * s33) : 0;
  c.rms23 = std::sqrt(0.5 * (s22 + s33) / n);
  c.rms1 = std::sqrt(c1.dot(c1) / n);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lum, mean, stddev);
  c.lum_std = stddev[0];
  return c;
}

}  // namespace

BayerDetection DetectBayer(const cv::Mat& single_channel, const BayerDetectionOptions& options) {
  BayerDetection d;
  if (single_channel.channels() != 1) {
    d.reason = "frame has " + std::to_string(single_channel.channels()) +
               " channels: already colour, not a mosaic";
    return d;
  }
  const int depth = single_channel.depth();
  if (depth != CV_8U && depth != CV_16U && depth != CV_32F) {
    throw Error("Bayer detection needs an 8-bit, 16-bit or float frame, got depth " +
                std::to_string(depth));
  }
  if (single_channel.rows < 32 || single_channel.cols < 32) {
    d.reason = "frame smaller than 32x32: too small to tell a mosaic";
    return d;
  }
  // Even size from the top-left corner, so phases keep their meaning.
  cv::Mat f;
  single_channel(cv::Rect(0, 0, single_channel.cols & ~1, single_channel.rows & ~1))
      .convertTo(f, CV_32F);
  const Carriers c = MeasureCarriers(f);
  const double lum = std::max(c.lum_std, 1e-12);
  d.scores.carrier_cosine = c.cos23;
  d.scores.rb_chroma_rel = c.rms23 / lum;
  d.scores.g_chroma_rel = c.rms1 / lum;
  char buf[320];
  if (std::abs(c.cos23) < options.min_carrier_cosine ||
      d.scores.rb_chroma_rel < options.min_rb_chroma_rel) {
    std::snprintf(buf, sizeof(buf),
                  "no 2x2 colour-filter periodicity (carrier cosine %.2f, need |.| >= %.2f; "
                  "R-B chroma %.3f of luminance, need >= %.3f): treated as gray",
                  c.cos23, options.min_carrier_cosine, d.scores.rb_chroma_rel,
                  options.min_rb_chroma_rel);
    d.reason = buf;
    return d;
  }
  d.is_mosaic = true;
  // Green on the anti-diagonal (cosine > 0): R/B at (0,0) and (1,1); else at
  // (0,1) and (1,0).
  const bool g_anti = c.cos23 > 0;
  const int ar = 0, ac = g_anti ? 0 : 1;  // phase a; b is (1 - ar, 1 - ac)
  // Green interpolated at every pixel from its 4 neighbours: at the R and B
  // sites those are all green, with the same stencil for both, so the two
  // detail correlations below are measured alike.
  cv::Mat green4;
  static const cv::Mat cross = (cv::Mat_<float>(3, 3) << 0, 0.25f, 0, 0.25f, 0, 0.25f, 0, 0.25f, 0);
  cv::filter2D(f, green4, CV_32F, cross, cv::Point(-1, -1), 0, cv::BORDER_REFLECT_101);
  const cv::Mat pa = Phase(f, ar, ac), pb = Phase(f, 1 - ar, 1 - ac);
  const double m_a = cv::mean(pa)[0], m_b = cv::mean(pb)[0];
  const double detail_diff = DetailCorrelation(Phase(green4, ar, ac), pa) -
                             DetailCorrelation(Phase(green4, 1 - ar, 1 - ac), pb);
  // Red vs blue: the gain-invariant detail cue when it is clear, else the
  // warm-scene prior on the means (see bayer.h).
  const bool detail_decides = std::abs(detail_diff) >= options.min_detail_correlation_diff;
  const bool a_is_red = detail_decides ? detail_diff > 0 : m_a >= m_b;
  if (g_anti) {
    d.pattern = a_is_red ? BayerPattern::kRGGB : BayerPattern::kBGGR;
  } else {
    d.pattern = a_is_red ? BayerPattern::kGRBG : BayerPattern::kGBRG;
  }
  const double m_red = a_is_red ? m_a : m_b, m_blue = a_is_red ? m_b : m_a;
  d.scores.red_blue_log_ratio = (m_red > 0 && m_blue > 0) ? std::log(m_red / m_blue) : 0;
  d.scores.red_blue_detail_diff = a_is_red ? detail_diff : -detail_diff;
  const bool weak = !detail_decides && d.scores.red_blue_log_ratio < 0.05;
  std::snprintf(buf, sizeof(buf),
                "Bayer %s (carrier cosine %.2f: green on the %s diagonal; red by %s: detail "
                "correlation R-B %+.3f, ln(R/B) %+.2f%s)",
                BayerPatternName(d.pattern), c.cos23, g_anti ? "anti" : "main",
                detail_decides ? "detail" : "brightness", d.scores.red_blue_detail_diff,
                d.scores.red_blue_log_ratio, weak ? "; weak: check or set --bayer" : "");
  d.reason = buf;
  return d;
}

BayerPattern ParseBayerOption(const std::string& value, bool* detect) {
  std::string v;
  for (char ch : value) v += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  // ROS encodings: bayer_rggb8, bayer_rggb16.
  if (v.rfind("bayer_", 0) == 0) {
    v = v.substr(6);
    while (!v.empty() && std::isdigit(static_cast<unsigned char>(v.back()))) v.pop_back();
  }
  if (detect != nullptr) *detect = false;
  if (v == "auto") {
    if (detect == nullptr)
      throw Error("--bayer auto: this caller needs a fixed pattern", "", "--bayer");
    *detect = true;
    return BayerPattern::kNone;
  }
  if (v == "none" || v == "mono" || v == "gray") return BayerPattern::kNone;
  if (v == "rg" || v == "rggb") return BayerPattern::kRGGB;
  if (v == "bg" || v == "bggr") return BayerPattern::kBGGR;
  if (v == "gr" || v == "grbg") return BayerPattern::kGRBG;
  if (v == "gb" || v == "gbrg") return BayerPattern::kGBRG;
  throw Error(
      "--bayer must be auto, none, RG, BG, GR or GB (the first row of the 2x2 block, "
      "as in ROS bayer_rggb8), got '" +
          value + "'",
      "", "--bayer");
}

}  // namespace evortho
