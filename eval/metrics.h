// Image-quality metrics for judging an orthomosaic against a reference, as
// the seeds (EvMAPPER, Cladera et al.) report them: PSNR colour, PSNR gray,
// SSIM and non-zero pixels, all over the pixels valid in both images.
//
// PSNR = 10 log10(255^2 / MSE) on 8-bit values.
// SSIM: Wang, Bovik, Sheikh, Simoncelli, "Image quality assessment: from error
// visibility to structural similarity", IEEE TIP 13(4), 2004: Gaussian window
// (11x11, sigma 1.5), C1 = (K1 L)^2, C2 = (K2 L)^2, population (co)variances.
// Border handling: the SSIM map is averaged over the pixels whose whole
// window lies inside the image and inside the pixels valid in both images
// (for fully valid images this is scikit-image's crop of (window-1)/2 px).
#pragma once

#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace evortho {

struct SsimOptions {
  // Side of the square Gaussian window (pixels, odd).
  int window_px = 11;
  // Standard deviation of the Gaussian window (pixels).
  double sigma_px = 1.5;
  // Stabilising constants relative to the data range (Wang et al. 2004).
  double k1 = 0.01;
  double k2 = 0.03;
  // Dynamic range of the pixel values (255 for 8-bit).
  double data_range = 255.0;
  // Rows processed at once (bounds memory on large references).
  int strip_rows = 512;

  bool Check(std::string* error) const;
};

struct ImageMetrics {
  // Pixels of the reference that are valid (alpha/nodata).
  int64_t reference_valid_pixels = 0;
  // Pixels valid in both the reference and the registered mosaic.
  int64_t valid_pixels = 0;
  // valid_pixels / reference_valid_pixels (0..1).
  double coverage = 0.0;
  // Mean squared error over valid pixels and all colour channels (8-bit^2).
  double mse_color = 0.0;
  // PSNR over all colour channels (dB; +inf for identical images).
  double psnr_color_db = 0.0;
  // Mean squared error of the gray images (8-bit^2).
  double mse_gray = 0.0;
  // PSNR of the gray images (dB; +inf for identical images).
  double psnr_gray_db = 0.0;
  // Mean SSIM of the gray images over `ssim_pixels` window centres.
  double ssim = 0.0;
  int64_t ssim_pixels = 0;
  // Non-zero pixels of the registered mosaic in the reference grid (a pixel
  // counts when it is valid and any channel is non-zero), as the seeds count
  // them (np.count_nonzero of the warped gray mosaic).
  int64_t nonzero_pixels = 0;
};

// Mean squared error over the pixels where `mask` (CV_8U, non-zero = use) is
// set; `a` and `b` are 8-bit with the same size and channels. Returns NaN for
// an empty mask. `count` (optional) receives the number of pixels used.
double MeanSquaredError(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask,
                        int64_t* count = nullptr);

// PSNR in dB from an MSE on `data_range` values: +inf for mse == 0.
double PsnrFromMse(double mse, double data_range = 255.0);

// Mean SSIM of two 8-bit gray images over the pixels whose whole window is
// inside `mask` (empty mask = all valid) and the image. `pixels` receives the
// number of window centres averaged (0 -> result NaN). `ssim_map` (optional)
// receives the CV_32F map (0 outside the counted pixels).
double MeanSsim(const cv::Mat& a_gray, const cv::Mat& b_gray, const cv::Mat& mask,
                const SsimOptions& options, int64_t* pixels = nullptr, cv::Mat* ssim_map = nullptr);

// Pixels where `mask` is set (empty = all) and any channel is non-zero.
int64_t CountNonZeroPixels(const cv::Mat& image, const cv::Mat& mask);

// 8-bit gray of an 8-bit BGR or gray image (OpenCV's BT.601 weights,
// rounded), so the gray metrics match cv::cvtColor(BGR2GRAY).
cv::Mat GrayOf(const cv::Mat& image8);

// All metrics of a registered mosaic against the reference. Both images are
// 8-bit in the same pixel grid with the same channels (gray or BGR); the
// masks are CV_8U (non-zero = valid, empty = all valid).
ImageMetrics ComputeImageMetrics(const SsimOptions& ssim_options, const cv::Mat& reference,
                                 const cv::Mat& reference_valid, const cv::Mat& registered,
                                 const cv::Mat& registered_valid);

}  // namespace evortho
