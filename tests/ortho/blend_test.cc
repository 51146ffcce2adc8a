// Blending against known truth on small images: the blend of identical
// images is that image, each side keeps its own value away from the seam,
// the seam is a monotone transition, holes take the fallback.
#include "ortho/blend.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include "core/error.h"

namespace evortho {
namespace {

constexpr int kSize = 64;

cv::Mat Constant(float v) { return cv::Mat(kSize, kSize, CV_32FC1, cv::Scalar(v)); }

// Left half (columns < kSize / 2) and right half.
std::vector<cv::Mat> HalfMasks() {
  cv::Mat left(kSize, kSize, CV_8U, cv::Scalar(0));
  left.colRange(0, kSize / 2).setTo(255);
  return {left, ~left};
}

BlendOptions Options(BlendMode mode) {
  BlendOptions o;
  o.mode = mode;
  o.levels = 3;
  o.feather_px = 3;
  return o;
}

TEST(Blend, ModeNamesRoundTrip) {
  for (BlendMode m : {BlendMode::kNone, BlendMode::kFeather, BlendMode::kMultiband})
    EXPECT_EQ(BlendModeFromName(BlendModeName(m)), m);
  EXPECT_THROW(BlendModeFromName("laplace"), Error);
}

TEST(Blend, MarginIsAMultipleOf16AndOfThePyramidStep) {
  for (int levels = 1; levels <= 6; ++levels) {
    BlendOptions o = Options(BlendMode::kMultiband);
    o.levels = levels;
    const int m = BlendMargin(o);
    EXPECT_EQ(m % 16, 0) << levels;
    EXPECT_EQ(m % (1 << levels), 0) << levels;
    EXPECT_GT(m, 0);
  }
}

TEST(Blend, IdenticalImagesBlendToThemselves) {
  cv::Mat ramp(kSize, kSize, CV_32FC1);
  for (int r = 0; r < kSize; ++r)
    for (int c = 0; c < kSize; ++c) ramp.at<float>(r, c) = 2.0f * c + r;
  for (BlendMode mode : {BlendMode::kNone, BlendMode::kFeather, BlendMode::kMultiband}) {
    const cv::Mat out = BlendImages(Options(mode), {ramp, ramp.clone()}, HalfMasks(), ramp);
    EXPECT_LT(cv::norm(out, ramp, cv::NORM_INF), 1e-3) << BlendModeName(mode);
  }
}

TEST(Blend, NoneTakesEachMaskedImageAndTheFallbackInHoles) {
  std::vector<cv::Mat> masks = HalfMasks();
  masks[1].rowRange(0, 8).setTo(0);  // a hole in the right half's top rows
  const cv::Mat out =
      BlendImages(Options(BlendMode::kNone), {Constant(10), Constant(30)}, masks, Constant(99));
  EXPECT_FLOAT_EQ(out.at<float>(20, 5), 10);
  EXPECT_FLOAT_EQ(out.at<float>(20, 60), 30);
  EXPECT_FLOAT_EQ(out.at<float>(2, 60), 99);
}

TEST(Blend, SeamsAreMonotoneTransitionsAndFarSidesKeepTheirValues) {
  for (BlendMode mode : {BlendMode::kFeather, BlendMode::kMultiband}) {
    const cv::Mat out =
        BlendImages(Options(mode), {Constant(10), Constant(30)}, HalfMasks(), Constant(0));
    const int r = kSize / 2;
    EXPECT_NEAR(out.at<float>(r, 0), 10, 0.5) << BlendModeName(mode);
    EXPECT_NEAR(out.at<float>(r, kSize - 1), 30, 0.5) << BlendModeName(mode);
    // Between the two values at the seam, and never going back.
    const float at_seam = out.at<float>(r, kSize / 2);
    EXPECT_GT(at_seam, 12) << BlendModeName(mode);
    EXPECT_LT(at_seam, 28) << BlendModeName(mode);
    for (int c = 1; c < kSize; ++c)
      EXPECT_GE(out.at<float>(r, c), out.at<float>(r, c - 1) - 1e-3f)
          << BlendModeName(mode) << " " << c;
    // Every row is the same (the seam is vertical).
    for (int rr = 0; rr < kSize; ++rr)
      EXPECT_NEAR(out.at<float>(rr, kSize / 2), at_seam, 1e-3) << BlendModeName(mode);
  }
}

TEST(Blend, BlenderFedOneByOneEqualsBlendImages) {
  const std::vector<cv::Mat> images = {Constant(10), Constant(30)};
  const std::vector<cv::Mat> masks = HalfMasks();
  for (BlendMode mode : {BlendMode::kNone, BlendMode::kFeather, BlendMode::kMultiband}) {
    Blender blender(Options(mode), Constant(0));
    for (size_t k = 0; k < images.size(); ++k) blender.Add(images[k], masks[k]);
    const cv::Mat a = blender.Result();
    const cv::Mat b = BlendImages(Options(mode), images, masks, Constant(0));
    EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0) << BlendModeName(mode);
  }
}

// The inputs are const: blending leaves the images and the fallback as
// they were (multiband once wrote a Laplacian into the first level).
TEST(Blend, LeavesItsInputsUnchanged) {
  const cv::Mat a = Constant(10), b = Constant(30), fallback = Constant(5);
  for (BlendMode mode : {BlendMode::kNone, BlendMode::kFeather, BlendMode::kMultiband}) {
    BlendImages(Options(mode), {a, b}, HalfMasks(), fallback);
    EXPECT_EQ(cv::norm(a, Constant(10), cv::NORM_INF), 0) << BlendModeName(mode);
    EXPECT_EQ(cv::norm(b, Constant(30), cv::NORM_INF), 0) << BlendModeName(mode);
    EXPECT_EQ(cv::norm(fallback, Constant(5), cv::NORM_INF), 0) << BlendModeName(mode);
  }
}

TEST(FillInvalid, FillsHolesFromTheValidPixels) {
  cv::Mat image = Constant(42);
  cv::Mat valid(kSize, kSize, CV_8U, cv::Scalar(255));
  valid(cv::Rect(10, 10, 20, 30)).setTo(0);
  image.setTo(0, ~valid);
  FillInvalid(valid, &image);
  EXPECT_LT(cv::norm(image, Constant(42), cv::NORM_INF), 1e-3);
}

}  // namespace
}  // namespace evortho
