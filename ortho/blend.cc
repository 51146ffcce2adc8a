#include "ortho/blend.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {

std::string BlendModeName(BlendMode mode) {
  switch (mode) {
    case BlendMode::kNone:
      return "none";
    case BlendMode::kFeather:
      return "feather";
    case BlendMode::kMultiband:
      return "multiband";
  }
  return "?";
}

BlendMode BlendModeFromName(const std::string& name) {
  if (name == "none") return BlendMode::kNone;
  if (name == "feather") return BlendMode::kFeather;
  if (name == "multiband") return BlendMode::kMultiband;
  throw Error("unknown blend mode '" + name + "' (none, feather, multiband)", "", "--blend");
}

bool BlendOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (levels < 1 || levels > 8) return fail("blend: levels must be in [1, 8]");
  if (!(feather_px > 0 && feather_px <= 200)) return fail("blend: feather_px must be in (0, 200]");
  return true;
}

int BlendMargin(const BlendOptions& options) {
  int m = 0;
  if (options.mode == BlendMode::kMultiband) {
    // pyrDown/pyrUp have 5-tap kernels: level l reaches ~2^(l+1) px; the
    // mask pyramid and the collapse each add about as much.
    m = 4 << options.levels;
  } else if (options.mode == BlendMode::kFeather) {
    m = static_cast<int>(std::ceil(4 * options.feather_px));
  }
  const int align =
      std::max(16, options.mode == BlendMode::kMultiband ? (1 << options.levels) : 16);
  return (m + align - 1) / align * align;
}

void FillInvalid(const cv::Mat& valid, cv::Mat* image) {
  if (image->empty()) return;
  const int n_valid = cv::countNonZero(valid);
  if (n_valid == 0 || n_valid == static_cast<int>(valid.total())) return;
  std::vector<cv::Mat> num, den;
  cv::Mat w;
  valid.convertTo(w, CV_32F, 1.0 / 255.0);
  cv::Mat wc;
  cv::Mat wn[] = {w, w, w, w};
  cv::merge(wn, image->channels(), wc);
  num.push_back(image->mul(wc));
  den.push_back(w);
  // Push: premultiplied averages down to where nothing is missing.
  while (num.back().cols > 1 || num.back().rows > 1) {
    double mn;
    cv::minMaxLoc(den.back(), &mn, nullptr);
    if (mn > 1e-6) break;
    cv::Mat a, b;
    cv::pyrDown(num.back(), a);
    cv::pyrDown(den.back(), b);
    num.push_back(a);
    den.push_back(b);
  }
  // Pull: normalise the coarsest, then fill each level from the coarser.
  cv::Mat filled;
  {
    const cv::Mat& d = den.back();
    cv::Mat dc, dd;
    cv::max(d, 1e-12, dd);
    cv::Mat ds[] = {dd, dd, dd, dd};
    cv::merge(ds, image->channels(), dc);
    cv::divide(num.back(), dc, filled);
  }
  for (int l = static_cast<int>(num.size()) - 2; l >= 0; --l) {
    cv::Mat up;
    cv::pyrUp(filled, up, num[l].size());
    // value = premultiplied + (1 - weight) * coarser estimate, weight <= 1.
    cv::Mat d;
    cv::min(den[l], 1.0, d);
    cv::Mat one_minus = 1.0 - d;
    cv::Mat om[] = {one_minus, one_minus, one_minus, one_minus};
    cv::Mat omc;
    cv::merge(om, image->channels(), omc);
    cv::Mat dn;
    cv::Mat dd;
    cv::max(den[l], 1.0, dd);  // premultiplied averages above 1 normalised
    cv::Mat dds[] = {dd, dd, dd, dd};
    cv::Mat ddc;
    cv::merge(dds, image->channels(), ddc);
    cv::divide(num[l], ddc, dn);
    filled = dn + up.mul(omc);
  }
  filled.copyTo(*image, valid == 0);
}

namespace {

std::vector<cv::Mat> Gaussian(const cv::Mat& m, int levels) {
  std::vector<cv::Mat> g{m};
  for (int l = 0; l < levels; ++l) {
    cv::Mat d;
    cv::pyrDown(g.back(), d);
    g.push_back(d);
  }
  return g;
}

cv::Mat Replicate(const cv::Mat& single, int channels) {
  if (channels == 1) return single;
  std::vector<cv::Mat> v(channels, single);
  cv::Mat out;
  cv::merge(v, out);
  return out;
}

}  // namespace

// A tiny weight for the fallback keeps every denominator positive.
constexpr float kFallbackWeight = 1e-6f;

Blender::Blender(const BlendOptions& options, const cv::Mat& fallback)
    : options_(options), channels_(fallback.channels()) {
  switch (options.mode) {
    case BlendMode::kNone:
      out_ = fallback.clone();
      break;
    case BlendMode::kFeather:
      acc_ = fallback * kFallbackWeight;
      wsum_ = cv::Mat(fallback.size(), CV_32F, cv::Scalar(kFallbackWeight));
      break;
    case BlendMode::kMultiband: {
      const int L = options.levels;
      std::vector<cv::Mat> g = Gaussian(fallback, L);
      for (int l = 0; l <= L; ++l) {
        // A new buffer for the band: g[0] is the caller's fallback, which
        // an assignment into a Mat sharing it would overwrite.
        cv::Mat lap;
        if (l < L) {
          cv::Mat up;
          cv::pyrUp(g[l + 1], up, g[l].size());
          lap = g[l] - up;
        } else {
          lap = g[l];
        }
        bands_.push_back(lap * kFallbackWeight);
        weights_.push_back(cv::Mat(g[l].size(), CV_32F, cv::Scalar(kFallbackWeight)));
      }
      break;
    }
  }
}

void Blender::Add(const cv::Mat& image, const cv::Mat& mask) {
  if (options_.mode == BlendMode::kNone) {
    image.copyTo(out_, mask);
    return;
  }
  cv::Mat w;
  mask.convertTo(w, CV_32F, 1.0 / 255.0);
  if (options_.mode == BlendMode::kFeather) {
    const int ks = 2 * static_cast<int>(std::ceil(3.5 * options_.feather_px)) + 1;
    cv::GaussianBlur(w, w, cv::Size(ks, ks), options_.feather_px, options_.feather_px,
                     cv::BORDER_REFLECT);
    acc_ += image.mul(Replicate(w, channels_));
    wsum_ += w;
    return;
  }
  const int L = options_.levels;
  std::vector<cv::Mat> gw = Gaussian(w, L);
  std::vector<cv::Mat> gi = Gaussian(image, L);
  for (int l = 0; l <= L; ++l) {
    cv::Mat lap;  // not gi[l]'s buffer: gi[0] is the caller's image
    if (l < L) {
      cv::Mat up;
      cv::pyrUp(gi[l + 1], up, gi[l].size());
      lap = gi[l] - up;
    } else {
      lap = gi[l];
    }
    bands_[l] += lap.mul(Replicate(gw[l], channels_));
    weights_[l] += gw[l];
  }
}

cv::Mat Blender::Result() const {
  if (options_.mode == BlendMode::kNone) return out_.clone();
  cv::Mat out;
  if (options_.mode == BlendMode::kFeather) {
    cv::divide(acc_, Replicate(wsum_, channels_), out);
    return out;
  }
  for (int l = options_.levels; l >= 0; --l) {
    cv::Mat band;
    cv::divide(bands_[l], Replicate(weights_[l], channels_), band);
    if (l == options_.levels) {
      out = band;
    } else {
      cv::Mat up;
      cv::pyrUp(out, up, band.size());
      out = band + up;
    }
  }
  return out;
}

cv::Mat BlendImages(const BlendOptions& options, const std::vector<cv::Mat>& images,
                    const std::vector<cv::Mat>& masks, const cv::Mat& fallback) {
  EVORTHO_CHECK(images.size() == masks.size());
  BlendOptions o = options;
  if (images.empty()) o.mode = BlendMode::kNone;
  Blender blender(o, fallback);
  for (size_t k = 0; k < images.size(); ++k) blender.Add(images[k], masks[k]);
  return blender.Result();
}

}  // namespace evortho
