#include "ortho/blend.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {

std::string BlendModeName(BlendMode mode) {
  switch (mode) {
    case BlendMode::kNone: return "none";
    case BlendMode::kFeather: return "feather";
    case BlendMode::kMultiband: return "multiband";
  }
  return "?";
}

BlendMode BlendModeFromName(const std::string& name) {
  if (name == "none") return BlendMode::kNone;
  if (name == "feather") return BlendMode::kFeather;
  if (name == "multiband") return BlendMode::kMultiband;
  throw Error("unknown blend mode '" + name + "' (none, feather, multiband)", "",
              "--blend");
}

bool BlendOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (levels < 1 || levels > 8) return fail("blend: levels must be in [1, 8]");
  if (!(feather_px > 0 && feather_px <= 200))
    return fail("blend: feather_px must be in (0, 200]");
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
  const int align = std::max(16, options.mode == BlendMode::kMultiband
                                     ? (1 << options.levels)
                                     : 16);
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

cv::Mat BlendImages(const BlendOptions& options,
                    const std::vector<cv::Mat>& images,
                    const std::vector<cv::Mat>& masks, const cv::Mat& fallback) {
  EVORTHO_CHECK(images.size() == masks.size());
  const int ch = fallback.channels();
  if (options.mode == BlendMode::kNone || images.empty()) {
    cv::Mat out = fallback.clone();
    for (size_t k = 0; k < images.size(); ++k) images[k].copyTo(out, masks[k]);
    return out;
  }
  // A tiny weight for the fallback keeps every denominator positive.
  const float kEps = 1e-6f;
  if (options.mode == BlendMode::kFeather) {
    cv::Mat acc = fallback * kEps;
    cv::Mat wsum(fallback.size(), CV_32F, cv::Scalar(kEps));
    for (size_t k = 0; k < images.size(); ++k) {
      cv::Mat w;
      masks[k].convertTo(w, CV_32F, 1.0 / 255.0);
      const int ks = 2 * static_cast<int>(std::ceil(3.5 * options.feather_px)) + 1;
      cv::GaussianBlur(w, w, cv::Size(ks, ks), options.feather_px, options.feather_px,
                       cv::BORDER_REFLECT);
      acc += images[k].mul(Replicate(w, ch));
      wsum += w;
    }
    cv::Mat out;
    cv::divide(acc, Replicate(wsum, ch), out);
    return out;
  }
  // Multiband.
  const int L = options.levels;
  std::vector<cv::Mat> acc, wsum;
  {
    std::vector<cv::Mat> g = Gaussian(fallback, L);
    for (int l = 0; l <= L; ++l) {
      cv::Mat lap = g[l];
      if (l < L) {
        cv::Mat up;
        cv::pyrUp(g[l + 1], up, g[l].size());
        lap = g[l] - up;
      }
      acc.push_back(lap * kEps);
      wsum.push_back(cv::Mat(g[l].size(), CV_32F, cv::Scalar(kEps)));
    }
  }
  for (size_t k = 0; k < images.size(); ++k) {
    cv::Mat w;
    masks[k].convertTo(w, CV_32F, 1.0 / 255.0);
    std::vector<cv::Mat> gw = Gaussian(w, L);
    std::vector<cv::Mat> gi = Gaussian(images[k], L);
    for (int l = 0; l <= L; ++l) {
      cv::Mat lap = gi[l];
      if (l < L) {
        cv::Mat up;
        cv::pyrUp(gi[l + 1], up, gi[l].size());
        lap = gi[l] - up;
      }
      acc[l] += lap.mul(Replicate(gw[l], ch));
      wsum[l] += gw[l];
    }
  }
  cv::Mat out;
  for (int l = L; l >= 0; --l) {
    cv::Mat band;
    cv::divide(acc[l], Replicate(wsum[l], ch), band);
    if (l == L) {
      out = band;
    } else {
      cv::Mat up;
      cv::pyrUp(out, up, band.size());
      out = band + up;
    }
  }
  return out;
}

}  // namespace evortho
