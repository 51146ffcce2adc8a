#include "eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {

bool SsimOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (window_px < 3 || window_px % 2 == 0) return fail("ssim.window_px must be odd and >= 3");
  if (!(sigma_px > 0)) return fail("ssim.sigma_px must be > 0");
  if (!(k1 > 0) || !(k2 > 0)) return fail("ssim.k1 and ssim.k2 must be > 0");
  if (!(data_range > 0)) return fail("ssim.data_range must be > 0");
  if (strip_rows < 1) return fail("ssim.strip_rows must be >= 1");
  return true;
}

namespace {

void CheckPair(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  EVORTHO_CHECK(a.size() == b.size());
  EVORTHO_CHECK(a.type() == b.type());
  EVORTHO_CHECK(a.depth() == CV_8U);
  EVORTHO_CHECK(mask.empty() || (mask.size() == a.size() && mask.type() == CV_8UC1));
}

}  // namespace

double MeanSquaredError(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, int64_t* count) {
  CheckPair(a, b, mask);
  const int channels = a.channels();
  const int row_values = a.cols * channels;
  double sum = 0.0;
  int64_t n = 0;
  for (int y = 0; y < a.rows; ++y) {
    const uint8_t* pa = a.ptr<uint8_t>(y);
    const uint8_t* pb = b.ptr<uint8_t>(y);
    const uint8_t* pm = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    int64_t row_sum = 0;  // exact: at most 65025 * row_values
    for (int i = 0; i < row_values; ++i) {
      if (pm && !pm[i / channels]) continue;
      const int d = int(pa[i]) - int(pb[i]);
      row_sum += d * d;
    }
    sum += double(row_sum);
    if (pm) {
      for (int x = 0; x < a.cols; ++x) n += pm[x] ? 1 : 0;
    } else {
      n += a.cols;
    }
  }
  if (count) *count = n;
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  return sum / (double(n) * channels);
}

double PsnrFromMse(double mse, double data_range) {
  if (std::isnan(mse)) return mse;
  if (mse <= 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(data_range * data_range / mse);
}

double MeanSsim(const cv::Mat& a_gray, const cv::Mat& b_gray, const cv::Mat& mask,
                const SsimOptions& options, int64_t* pixels, cv::Mat* ssim_map) {
  CheckPair(a_gray, b_gray, mask);
  EVORTHO_CHECK(a_gray.channels() == 1);
  std::string why;
  EVORTHO_CHECK(options.Check(&why));
  const int r = options.window_px / 2;
  const int w = a_gray.cols, h = a_gray.rows;

  // Window centres to average: the whole window inside the image and the
  // valid mask (erosion with a zero border).
  cv::Mat centres;
  {
    cv::Mat m = mask.empty() ? cv::Mat(a_gray.size(), CV_8UC1, cv::Scalar(255)) : (mask != 0);
    cv::erode(m, centres,
              cv::getStructuringElement(cv::MORPH_RECT, {options.window_px, options.window_px}),
              {-1, -1}, 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  if (ssim_map) *ssim_map = cv::Mat::zeros(a_gray.size(), CV_32F);

  const double c1 = std::pow(options.k1 * options.data_range, 2);
  const double c2 = std::pow(options.k2 * options.data_range, 2);
  const cv::Mat kernel = cv::getGaussianKernel(options.window_px, options.sigma_px, CV_64F);
  double sum = 0.0;
  int64_t n = 0;
  for (int y0 = 0; y0 < h; y0 += options.strip_rows) {
    const int y1 = std::min(h, y0 + options.strip_rows);
    if (cv::countNonZero(centres.rowRange(y0, y1)) == 0) continue;
    // Strip with a halo of r rows so filtered values at y0..y1 are exact.
    const int s0 = std::max(0, y0 - r), s1 = std::min(h, y1 + r);
    cv::Mat a, b;
    a_gray.rowRange(s0, s1).convertTo(a, CV_64F);
    b_gray.rowRange(s0, s1).convertTo(b, CV_64F);
    auto blur = [&](const cv::Mat& src) {
      cv::Mat dst;
      cv::sepFilter2D(src, dst, CV_64F, kernel, kernel, {-1, -1}, 0, cv::BORDER_REFLECT);
      return dst;
    };
    const cv::Mat mu_a = blur(a), mu_b = blur(b);
    const cv::Mat aa = blur(a.mul(a)), bb = blur(b.mul(b)), ab = blur(a.mul(b));
    for (int y = y0; y < y1; ++y) {
      const int sy = y - s0;
      const uint8_t* pc = centres.ptr<uint8_t>(y);
      const double* ma = mu_a.ptr<double>(sy);
      const double* mb = mu_b.ptr<double>(sy);
      const double* saa = aa.ptr<double>(sy);
      const double* sbb = bb.ptr<double>(sy);
      const double* sab = ab.ptr<double>(sy);
      float* out = ssim_map ? ssim_map->ptr<float>(y) : nullptr;
      for (int x = 0; x < w; ++x) {
        if (!pc[x]) continue;
        const double var_a = saa[x] - ma[x] * ma[x];
        const double var_b = sbb[x] - mb[x] * mb[x];
        const double cov = sab[x] - ma[x] * mb[x];
        const double s = ((2 * ma[x] * mb[x] + c1) * (2 * cov + c2)) /
                         ((ma[x] * ma[x] + mb[x] * mb[x] + c1) * (var_a + var_b + c2));
        sum += s;
        ++n;
        if (out) out[x] = float(s);
      }
    }
  }
  if (pixels) *pixels = n;
  if (n == 0) return std::numeric_limits<double>::quiet_NaN();
  return sum / double(n);
}

int64_t CountNonZeroPixels(const cv::Mat& image, const cv::Mat& mask) {
  EVORTHO_CHECK(image.depth() == CV_8U);
  EVORTHO_CHECK(mask.empty() || (mask.size() == image.size() && mask.type() == CV_8UC1));
  const int c = image.channels();
  int64_t n = 0;
  for (int y = 0; y < image.rows; ++y) {
    const uint8_t* p = image.ptr<uint8_t>(y);
    const uint8_t* pm = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) {
      if (pm && !pm[x]) continue;
      bool any = false;
      for (int k = 0; k < c; ++k) any = any || p[x * c + k] != 0;
      n += any ? 1 : 0;
    }
  }
  return n;
}

cv::Mat GrayOf(const cv::Mat& image8) {
  EVORTHO_CHECK(image8.depth() == CV_8U);
  if (image8.channels() == 1) return image8;
  cv::Mat gray;
  cv::cvtColor(image8, gray, image8.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return gray;
}

ImageMetrics ComputeImageMetrics(const SsimOptions& ssim_options, const cv::Mat& reference,
                                 const cv::Mat& reference_valid, const cv::Mat& registered,
                                 const cv::Mat& registered_valid) {
  CheckPair(reference, registered, reference_valid);
  CheckPair(reference, registered, registered_valid);
  const cv::Mat all(reference.size(), CV_8UC1, cv::Scalar(255));
  const cv::Mat ref_valid = reference_valid.empty() ? all : (reference_valid != 0);
  const cv::Mat reg_valid = registered_valid.empty() ? all : (registered_valid != 0);
  const cv::Mat both = ref_valid & reg_valid;

  ImageMetrics m;
  m.reference_valid_pixels = cv::countNonZero(ref_valid);
  m.mse_color = MeanSquaredError(reference, registered, both, &m.valid_pixels);
  m.coverage = m.reference_valid_pixels > 0
                   ? double(m.valid_pixels) / double(m.reference_valid_pixels)
                   : 0.0;
  m.psnr_color_db = PsnrFromMse(m.mse_color, ssim_options.data_range);
  const cv::Mat ref_gray = GrayOf(reference), reg_gray = GrayOf(registered);
  m.mse_gray = MeanSquaredError(ref_gray, reg_gray, both);
  m.psnr_gray_db = PsnrFromMse(m.mse_gray, ssim_options.data_range);
  m.ssim = MeanSsim(ref_gray, reg_gray, both, ssim_options, &m.ssim_pixels);
  m.nonzero_pixels = CountNonZeroPixels(registered, reg_valid);
  return m;
}

}  // namespace evortho
