#include "events/fusion.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {
namespace {

// 1 x 2 image: BGR pixels (0.2, 0.4, 0.6) and (0.1, 0.1, 0.7); pan 0.5, 0.3.
void TinyInputs(cv::Mat* rgb, cv::Mat* pan) {
  *rgb = cv::Mat(1, 2, CV_32FC3);
  rgb->at<cv::Vec3f>(0, 0) = cv::Vec3f(0.2f, 0.4f, 0.6f);
  rgb->at<cv::Vec3f>(0, 1) = cv::Vec3f(0.1f, 0.1f, 0.7f);
  *pan = (cv::Mat_<float>(1, 2) << 0.5f, 0.3f);
}

TEST(Fusion, BroveyHandComputed) {
  cv::Mat rgb, pan;
  TinyInputs(&rgb, &pan);
  FusionOptions o;
  const cv::Mat out = FuseBrovey(o, rgb, pan);
  // W = 0.4 -> ratio 1.25; W = 0.3 -> ratio 1.0.
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[0], 0.25, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[1], 0.5, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[2], 0.75, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 1)[2], 0.7, 1e-6);
  // Weighted form: weights (R, G, B) = (0.5, 0.3, 0.2): W = 0.3+0.12+0.04 = 0.46.
  o.weights_rgb = {0.5, 0.3, 0.2};
  EXPECT_NEAR(FuseBrovey(o, rgb, pan).at<cv::Vec3f>(0, 0)[1], 0.4 * 0.5 / 0.46, 1e-6);
}

TEST(Fusion, EsriHandComputed) {
  cv::Mat rgb, pan;
  TinyInputs(&rgb, &pan);
  const cv::Mat out = FuseEsri(FusionOptions(), rgb, pan);
  // P - W = +0.1 and 0.0.
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[0], 0.3, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[2], 0.7, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 1)[1], 0.1, 1e-6);
}

TEST(Fusion, MeanHandComputedAndClamped) {
  cv::Mat rgb, pan;
  TinyInputs(&rgb, &pan);
  const cv::Mat out = FuseMean(rgb, pan);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 0)[0], 0.35, 1e-6);
  EXPECT_NEAR(out.at<cv::Vec3f>(0, 1)[2], 0.5, 1e-6);
  // Brovey can exceed 1: clamped.
  pan.at<float>(0, 0) = 1.0f;
  EXPECT_NEAR(FuseBrovey(FusionOptions(), rgb, pan).at<cv::Vec3f>(0, 0)[2], 1.0, 1e-6);
}

cv::Mat RandomRgb(int w, int h, unsigned seed) {
  cv::Mat rgb(h, w, CV_32FC3);
  cv::RNG rng(seed);
  rng.fill(rgb, cv::RNG::UNIFORM, 0.1, 0.9);
  return rgb;
}

TEST(Fusion, GsaHandComputedOn3x3) {
  const cv::Mat rgb = RandomRgb(3, 3, 1);
  cv::Mat pan(3, 3, CV_32F);
  cv::RNG rng(2);
  rng.fill(pan, cv::RNG::UNIFORM, 0.0, 1.0);
  FusionOptions o;
  o.lowpass_sigma_px = 0;  // fit on P itself
  const cv::Mat out = FuseGsa(o, rgb, pan);
  // Independent computation in doubles.
  Eigen::MatrixXd a(9, 4);
  Eigen::VectorXd p(9);
  for (int i = 0; i < 9; ++i) {
    const cv::Vec3f v = rgb.at<cv::Vec3f>(i / 3, i % 3);
    a.row(i) << v[0], v[1], v[2], 1.0;
    p[i] = pan.at<float>(i / 3, i % 3);
  }
  const Eigen::Vector4d coef = a.colPivHouseholderQr().solve(p);
  const Eigen::VectorXd inten = a * coef;
  auto mean = [](const Eigen::VectorXd& v) { return v.mean(); };
  auto cov = [&](const Eigen::VectorXd& u, const Eigen::VectorXd& v) {
    return ((u.array() - mean(u)) * (v.array() - mean(v))).mean();
  };
  const double scale = std::sqrt(cov(inten, inten) / cov(p, p));
  for (int i = 0; i < 9; ++i) {
    const double pm = (p[i] - mean(p)) * scale + mean(inten);
    for (int k = 0; k < 3; ++k) {
      const Eigen::VectorXd xk = a.col(k);
      const double g = cov(xk, inten) / cov(inten, inten);
      const double expect = std::clamp(xk[i] + g * (pm - inten[i]), 0.0, 1.0);
      EXPECT_NEAR(out.at<cv::Vec3f>(i / 3, i % 3)[k], expect, 2e-4) << i << " " << k;
    }
  }
  // P that is exactly a combination of the bands injects nothing.
  std::vector<cv::Mat> ch;
  cv::split(rgb, ch);
  const cv::Mat exact = ch[0] * 0.2 + ch[1] * 0.5 + ch[2] * 0.3 + 0.05;
  EXPECT_LT(cv::norm(FuseGsa(o, rgb, exact), rgb, cv::NORM_INF), 1e-4);
}

TEST(Fusion, GlpHandComputed) {
  const cv::Mat rgb = RandomRgb(9, 7, 3);
  cv::Mat pan(7, 9, CV_32F);
  cv::RNG rng(4);
  rng.fill(pan, cv::RNG::UNIFORM, 0.0, 1.0);
  FusionOptions o;
  o.lowpass_sigma_px = 1.5;
  const cv::Mat out = FuseGlp(o, rgb, pan);
  const cv::Mat w = Intensity(rgb, o.weights_rgb);
  cv::Scalar mp, sp, mw, sw;
  cv::meanStdDev(pan, mp, sp);
  cv::meanStdDev(w, mw, sw);
  const cv::Mat pm = (pan - mp[0]) * (sw[0] / sp[0]) + mw[0];
  cv::Mat pm_low, rgb_low;
  cv::GaussianBlur(pm, pm_low, cv::Size(0, 0), 1.5, 1.5, cv::BORDER_REFLECT);
  cv::GaussianBlur(rgb, rgb_low, cv::Size(0, 0), 1.5, 1.5, cv::BORDER_REFLECT);
  std::vector<cv::Mat> ch;
  cv::split(rgb, ch);
  for (int k = 0; k < 3; ++k) {
    cv::Scalar mk, sk;
    cv::meanStdDev(ch[k], mk, sk);
    const double cov = cv::mean((ch[k] - mk[0]).mul(w - mw[0]))[0];
    const double g = cov / (sw[0] * sw[0]);
    const int y = 3, x = 4;
    const double expect = std::clamp(
        rgb_low.at<cv::Vec3f>(y, x)[k] + g * (pm.at<float>(y, x) - pm_low.at<float>(y, x)), 0.0,
        1.0);
    EXPECT_NEAR(out.at<cv::Vec3f>(y, x)[k], expect, 1e-4);
  }
}

TEST(Fusion, UnknownMethodAndBadInputs) {
  cv::Mat rgb, pan;
  TinyInputs(&rgb, &pan);
  FusionInputs in;
  in.rgb = rgb;
  in.pan = pan;
  EXPECT_THROW(Fuse("nope", FusionOptions(), in), Error);
  // A removed method is an error naming it and what replaces it.
  try {
    Fuse("night", FusionOptions(), in);
    ADD_FAILURE() << "night must be rejected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("'night' was removed"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("quality"), std::string::npos) << e.what();
  }
  in.pan = cv::Mat(2, 2, CV_32F, cv::Scalar(0));
  EXPECT_THROW(Fuse("mean", FusionOptions(), in), Error);
  FusionOptions bad;
  bad.weights_rgb = {0.5, 0.5, 0.5};
  std::string err;
  EXPECT_FALSE(bad.Check(&err));
}

}  // namespace
}  // namespace evortho
