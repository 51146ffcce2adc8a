#include "events/quality_fusion.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "events/fusion.h"

namespace evortho {
namespace {

constexpr double kThird[3] = {1.0 / 3, 1.0 / 3, 1.0 / 3};

float ToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}
float FromSrgb(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

// Linear reflectance with mean ~0.18 as seen from the air: flat fields and
// roofs of different levels (3 x 4 blocks), speckle (white noise blurred by
// 1 px) in half of them, smooth shading and a dark road across.
cv::Mat Texture(int w, int h) {
  cv::Mat t(h, w, CV_32F), speckle(h, w, CV_32F);
  cv::RNG rng(7);
  rng.fill(speckle, cv::RNG::NORMAL, 0.0, 1.0);
  cv::GaussianBlur(speckle, speckle, cv::Size(0, 0), 1.0);
  const float level[12] = {0.10f, 0.25f, 0.18f, 0.30f, 0.12f, 0.22f,
                           0.15f, 0.28f, 0.20f, 0.09f, 0.26f, 0.16f};
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int b = (y * 3 / h) * 4 + x * 4 / w;
      float v = level[b] * (1 + 0.2f * std::sin(x * 0.05f + y * 0.03f));
      if (b % 2 == 0) v *= 1 + 0.4f * speckle.at<float>(y, x);
      if (x > 40 && x < 52) v = 0.05f;
      t.at<float>(y, x) = std::max(v, 0.03f);
    }
  return t;
}

// Linear gray -> CV_32FC3 sRGB quantised to 8 bit, with Poisson-Gaussian noise
// for `electrons` at level 1 (0 = none), clipped at 1.
cv::Mat Camera(const cv::Mat& lin, double scale, double electrons, unsigned seed) {
  std::mt19937 rng(seed);
  cv::Mat out(lin.size(), CV_32FC3);
  for (int y = 0; y < lin.rows; ++y)
    for (int x = 0; x < lin.cols; ++x)
      for (int k = 0; k < 3; ++k) {
        double v = lin.at<float>(y, x) * scale * (0.9 + 0.1 * k);  // a tint
        if (electrons > 0) {
          std::poisson_distribution<int> p(std::max(0.0, v * electrons));
          std::normal_distribution<double> read(0, 3);
          v = (p(rng) + read(rng)) / electrons;
        }
        out.at<cv::Vec3f>(y, x)[k] = std::round(ToSrgb(float(v)) * 255) / 255;
      }
  return out;
}

cv::Mat LinearGray(const cv::Mat& srgb) {
  cv::Mat g(srgb.size(), CV_32F);
  for (int y = 0; y < srgb.rows; ++y)
    for (int x = 0; x < srgb.cols; ++x) {
      const cv::Vec3f p = srgb.at<cv::Vec3f>(y, x);
      g.at<float>(y, x) = (FromSrgb(p[0]) + FromSrgb(p[1]) + FromSrgb(p[2])) / 3;
    }
  return g;
}

// Correlation of log a and log b over mask (shape only: exposure-free).
double LogCorrelation(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask) {
  cv::Mat la, lb;
  cv::log(cv::max(a, 1e-4), la);
  cv::log(cv::max(b, 1e-4), lb);
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(la, ma, sa, mask);
  cv::meanStdDev(lb, mb, sb, mask);
  const cv::Mat p = (la - ma[0]).mul(lb - mb[0]);
  return cv::mean(p, mask)[0] / (sa[0] * sb[0] + 1e-12);
}

class QualityFusion : public ::testing::Test {
 protected:
  void SetUp() override {
    truth_ = Texture(w_, h_);
    cv::log(truth_, events_);  // sharp events: log intensity, gain 1
    inner_ = cv::Mat::zeros(h_, w_, CV_8U);
    inner_(cv::Rect(8, 8, w_ - 16, h_ - 16)).setTo(255);
  }
  const int w_ = 120, h_ = 80;
  cv::Mat truth_, events_, inner_;
};

TEST_F(QualityFusion, CleanRgbIsKept) {
  const cv::Mat rgb = Camera(truth_, 1.0, 0, 1);
  QualityFusionWeights q;
  const cv::Mat out = FuseQuality(QualityFusionOptions(), kThird, rgb, events_, {}, &q);
  EXPECT_GT(cv::mean(q.rgb_weight)[0], 0.95);
  EXPECT_EQ(cv::countNonZero(q.saturated), 0);
  EXPECT_NEAR(q.exposure_gain, 1.0, 1e-9);
  EXPECT_NEAR(q.flattening, 0.0, 1e-9);
  // fusion ~ RGB: within one 8-bit level almost everywhere.
  cv::Mat diff;
  cv::absdiff(out, rgb, diff);
  EXPECT_LT(cv::mean(diff)[0], 0.5 / 255);
  EXPECT_GT(cv::PSNR(out * 255, rgb * 255, 255), 45.0);
}

TEST_F(QualityFusion, DarkNoisyRgbTakesEventStructureAndIsExposed) {
  // 16x underexposed with 60 electrons at full scale: SNR ~1 per pixel.
  const cv::Mat rgb = Camera(truth_, 1.0 / 16, 60.0 * 16, 2);
  QualityFusionWeights q;
  // Evenly lit: an illumination field as wide as the image (the default,
  // 0.06 x width, is sized for lamp pools in 320 px frames and would flatten
  // this small image's 30 px blocks).
  QualityFusionOptions o;
  o.illumination_sigma_frac = 0.5;
  const cv::Mat out = FuseQuality(o, kThird, rgb, events_, {}, &q);
  EXPECT_LT(cv::mean(q.rgb_weight, inner_)[0], 0.3);
  EXPECT_GT(q.noise_a, 0.0);
  EXPECT_NEAR(q.flattening, 1.0, 1e-9);
  EXPECT_GT(q.exposure_gain, 8.0);
  const cv::Mat out_y = LinearGray(out);
  EXPECT_NEAR(cv::mean(out_y, inner_)[0], 0.18, 0.04);
  const double c_rgb = LogCorrelation(LinearGray(rgb), truth_, inner_);
  const double c_out = LogCorrelation(out_y, truth_, inner_);
  EXPECT_GT(c_out, 0.9);
  EXPECT_GT(c_out, c_rgb + 0.1) << c_rgb;
}

TEST_F(QualityFusion, SaturatedRgbTakesEventStructureInside) {
  // A glare disk 41x brighter: RGB clips there, events see log 41 + texture.
  cv::Mat glare = cv::Mat::zeros(h_, w_, CV_8U);
  cv::circle(glare, {80, 40}, 18, cv::Scalar(255), -1);
  cv::Mat lit = truth_.clone();
  lit.setTo(0, glare);
  cv::Mat bright = truth_ * 41.0;
  bright.copyTo(lit, glare);
  cv::Mat ev;
  cv::log(lit, ev);
  const cv::Mat rgb = Camera(lit, 1.0, 0, 3);
  QualityFusionWeights q;
  const cv::Mat out = FuseQuality(QualityFusionOptions(), kThird, rgb, ev, {}, &q);
  cv::Mat core;
  cv::erode(glare, core, cv::Mat(), cv::Point(-1, -1), 3);
  EXPECT_GT(cv::countNonZero(q.saturated & core), 0.99 * cv::countNonZero(core));
  EXPECT_LT(cv::mean(q.rgb_weight, core)[0], 1e-6);
  // Inside: RGB is flat white, the fusion follows the texture.
  EXPECT_LT(std::abs(LogCorrelation(LinearGray(rgb) + 1e-3, truth_, core)), 0.2);
  EXPECT_GT(LogCorrelation(LinearGray(out), truth_, core), 0.8);
  // Outside, away from the disk, RGB is kept.
  cv::Mat far;
  cv::dilate(glare, far, cv::Mat(), cv::Point(-1, -1), 8);
  far = (far == 0) & inner_;
  cv::Mat diff;
  cv::absdiff(out, rgb, diff);
  EXPECT_LT(cv::mean(diff, far)[0], 1.0 / 255);
}

TEST_F(QualityFusion, BlurredRgbTakesEventDetail) {
  cv::Mat blurred;
  cv::GaussianBlur(truth_, blurred, cv::Size(0, 0), 2.5);
  const cv::Mat rgb = Camera(blurred, 1.0, 0, 4);
  QualityFusionWeights q;
  const cv::Mat out = FuseQuality(QualityFusionOptions(), kThird, rgb, events_, {}, &q);
  EXPECT_LT(cv::mean(q.rgb_weight, inner_)[0], 0.6);
  EXPECT_NEAR(q.exposure_gain, 1.0, 1e-9);
  // Error of the log luminance against the truth: lower than the blurred RGB's.
  auto log_rms = [&](const cv::Mat& srgb) {
    cv::Mat a, b;
    cv::log(cv::max(LinearGray(srgb), 1e-4), a);
    cv::log(truth_, b);
    cv::Mat d = a - b;
    const double m = cv::mean(d, inner_)[0];
    d -= m;
    return std::sqrt(cv::mean(d.mul(d), inner_)[0]);
  };
  EXPECT_LT(log_rms(out), 0.8 * log_rms(rgb)) << log_rms(rgb);
}

TEST_F(QualityFusion, BadOptionsAndInputsAreErrors) {
  const cv::Mat rgb = Camera(truth_, 1.0, 0, 1);
  QualityFusionOptions o;
  std::string error;
  EXPECT_TRUE(o.Check(&error));
  o.event_error_share = 1.0;
  EXPECT_FALSE(o.Check(&error));
  EXPECT_THROW(FuseQuality(o, kThird, rgb, events_, {}), Error);
  EXPECT_THROW(FuseQuality(QualityFusionOptions(), kThird, rgb, cv::Mat(4, 4, CV_32F), {}), Error);
  // Through Fuse(): the raw log events are used when given.
  FusionInputs in;
  in.rgb = rgb;
  in.pan = cv::Mat(h_, w_, CV_32F, cv::Scalar(0.5));
  in.log_events = events_;
  const cv::Mat out = Fuse("quality", FusionOptions(), in);
  EXPECT_EQ(out.size(), rgb.size());
}

}  // namespace
}  // namespace evortho
