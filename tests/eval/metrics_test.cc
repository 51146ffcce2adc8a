#include "eval/metrics.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

namespace evortho {
namespace {

TEST(MetricsTest, MseAndPsnrByHand) {
  // Differences 2, 0, -3, 0: MSE = 13 / 4.
  const cv::Mat a = (cv::Mat_<uint8_t>(2, 2) << 10, 20, 30, 40);
  const cv::Mat b = (cv::Mat_<uint8_t>(2, 2) << 12, 20, 27, 40);
  int64_t n = 0;
  const double mse = MeanSquaredError(a, b, {}, &n);
  EXPECT_EQ(n, 4);
  EXPECT_DOUBLE_EQ(mse, 3.25);
  // 10 log10(255^2 / 3.25), computed by hand.
  EXPECT_NEAR(PsnrFromMse(mse), 43.01196999889036, 1e-9);
  EXPECT_TRUE(std::isinf(PsnrFromMse(0.0)));
}

TEST(MetricsTest, MaskExcludesPixels) {
  const cv::Mat a = (cv::Mat_<uint8_t>(2, 2) << 10, 20, 30, 40);
  const cv::Mat b = (cv::Mat_<uint8_t>(2, 2) << 12, 20, 27, 40);
  const cv::Mat mask = (cv::Mat_<uint8_t>(2, 2) << 255, 255, 0, 255);
  int64_t n = 0;
  // Remaining differences 2, 0, 0: MSE = 4 / 3.
  EXPECT_DOUBLE_EQ(MeanSquaredError(a, b, mask, &n), 4.0 / 3.0);
  EXPECT_EQ(n, 3);
  EXPECT_TRUE(std::isnan(MeanSquaredError(a, b, cv::Mat::zeros(2, 2, CV_8U))));
}

TEST(MetricsTest, ColourMseAveragesChannels) {
  cv::Mat a(1, 2, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat b(1, 2, CV_8UC3, cv::Scalar(0, 0, 0));
  b.at<cv::Vec3b>(0, 0) = {3, 0, 0};
  b.at<cv::Vec3b>(0, 1) = {0, 4, 5};
  // (9 + 16 + 25) / (2 pixels * 3 channels).
  EXPECT_DOUBLE_EQ(MeanSquaredError(a, b, {}), 50.0 / 6.0);
}

TEST(MetricsTest, SsimOfConstantImagesByHand) {
  // 11x11: a single window centre. Means 100 and 110, no variance:
  // SSIM = (2*100*110 + C1) / (100^2 + 110^2 + C1), C1 = (0.01*255)^2.
  const cv::Mat a(11, 11, CV_8U, cv::Scalar(100));
  const cv::Mat b(11, 11, CV_8U, cv::Scalar(110));
  int64_t n = 0;
  const double s = MeanSsim(a, b, {}, SsimOptions(), &n);
  EXPECT_EQ(n, 1);
  EXPECT_NEAR(s, 0.9954764440915066, 1e-12);
}

TEST(MetricsTest, SsimIdenticalIsOneAndNegatedIsLow) {
  std::mt19937 rng(3);
  cv::Mat a(40, 50, CV_8U);
  cv::randu(a, 0, 256);
  int64_t n = 0;
  EXPECT_NEAR(MeanSsim(a, a, {}, SsimOptions(), &n), 1.0, 1e-12);
  EXPECT_EQ(n, (40 - 10) * (50 - 10));  // the 5 px border is cropped
  const cv::Mat inv = 255 - a;
  EXPECT_LT(MeanSsim(a, inv, {}, SsimOptions()), -0.5);
}

TEST(MetricsTest, SsimCountsOnlyWindowsInsideTheMask) {
  cv::Mat a(20, 20, CV_8U), b;
  cv::randu(a, 0, 256);
  b = a.clone();
  cv::Mat mask(20, 20, CV_8U, cv::Scalar(255));
  mask.at<uint8_t>(0, 0) = 0;  // removes only the window centred at (5, 5)
  int64_t n = 0;
  MeanSsim(a, b, mask, SsimOptions(), &n);
  EXPECT_EQ(n, 10 * 10 - 1);
  // An invalid pixel changes nothing where it is excluded: corrupt it.
  b.at<uint8_t>(0, 0) = 255 - a.at<uint8_t>(0, 0);
  EXPECT_NEAR(MeanSsim(a, b, mask, SsimOptions()), 1.0, 1e-12);
}

TEST(MetricsTest, SsimStripsGiveTheWholeImageResult) {
  cv::Mat a(300, 90, CV_8U), b;
  cv::randu(a, 0, 256);
  cv::GaussianBlur(a, a, {0, 0}, 2.0);
  cv::Mat noise(a.size(), CV_8S);
  cv::randn(noise, 0, 10);
  cv::add(a, noise, b, cv::noArray(), CV_8U);
  SsimOptions whole, strips;
  whole.strip_rows = 1000;
  strips.strip_rows = 37;
  EXPECT_NEAR(MeanSsim(a, b, {}, whole), MeanSsim(a, b, {}, strips), 1e-12);
}

TEST(MetricsTest, ComputeImageMetricsCoverageAndNonZero) {
  cv::Mat ref(10, 10, CV_8UC3, cv::Scalar(50, 60, 70));
  cv::Mat reg = ref.clone();
  cv::Mat reg_valid = cv::Mat::zeros(10, 10, CV_8U);
  reg_valid(cv::Rect(0, 0, 10, 4)).setTo(255);  // 40 % of the reference
  reg.setTo(cv::Scalar::all(0), reg_valid == 0);
  reg.at<cv::Vec3b>(0, 0) = {0, 0, 0};  // a valid but black pixel
  const ImageMetrics m = ComputeImageMetrics(SsimOptions(), ref, {}, reg, reg_valid);
  EXPECT_EQ(m.reference_valid_pixels, 100);
  EXPECT_EQ(m.valid_pixels, 40);
  EXPECT_DOUBLE_EQ(m.coverage, 0.4);
  EXPECT_EQ(m.nonzero_pixels, 39);
  // One pixel off by (50, 60, 70) over 40 pixels * 3 channels.
  EXPECT_DOUBLE_EQ(m.mse_color, (50.0 * 50 + 60 * 60 + 70 * 70) / 120.0);
}

TEST(MetricsTest, OptionsCheck) {
  SsimOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why));
  o.window_px = 10;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("odd"), std::string::npos);
}

}  // namespace
}  // namespace evortho
