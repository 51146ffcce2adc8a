#include "sfm/features.h"

#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "tests/sfm/synthetic.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

cv::Mat Texture(int size = 320) { return testing::MakeTexture(size, 11); }

TEST(Features, SiftFindsTargetCountAndRootSiftIsUnitL2) {
  FeatureOptions o;
  o.features_per_megapixel = 6000;
  o.min_features = 100;
  const ImageFeatures f = ExtractImageFeatures(o, Texture());
  // 320 x 320 = 0.1 MP -> 614 target.
  EXPECT_GT(f.size(), 400u);
  EXPECT_LE(f.size(), 620u);
  ASSERT_EQ(f.descriptors.rows, static_cast<int>(f.size()));
  EXPECT_EQ(f.descriptors.cols, 128);
  for (int r = 0; r < f.descriptors.rows; r += 50)
    EXPECT_NEAR(cv::norm(f.descriptors.row(r)), 1.0, 1e-4);  // sqrt of L1-normalised
  EXPECT_EQ(f.colors.size(), f.size());
}

TEST(Features, OrbAndAkazeAreBinary) {
  for (FeatureType t : {FeatureType::kOrb, FeatureType::kAkaze}) {
    FeatureOptions o;
    o.type = t;
    o.features_per_megapixel = 1000;  // 0.1 MP -> 102, raised to the minimum
    o.min_features = 300;
    const ImageFeatures f = ExtractImageFeatures(o, Texture());
    EXPECT_TRUE(f.IsBinary()) << FeatureTypeName(t);
    EXPECT_GT(f.size(), 100u) << FeatureTypeName(t);
    EXPECT_LE(static_cast<int>(f.size()), 300 + 20) << FeatureTypeName(t);
  }
}

TEST(Features, DarkSixteenBitImageStillYieldsFeatures) {
  // The texture squeezed into 1 % of the 16-bit range: almost black.
  cv::Mat dark16;
  Texture().convertTo(dark16, CV_16U, 2.5, 100);  // values 100..740 of 65535
  FeatureOptions o;
  o.min_features = 300;
  const ImageFeatures normalized = ExtractImageFeatures(o, dark16);
  o.contrast = ContrastNormalization::kNone;
  const ImageFeatures plain = ExtractImageFeatures(o, dark16);
  EXPECT_GT(normalized.size(), 250u);
  EXPECT_LT(plain.size(), normalized.size() / 4);
}

TEST(Features, KeypointsAreInFullResolutionPixelsWhenDownscaled) {
  // A bright dot: detected at the same place with and without downscaling.
  cv::Mat img = Texture(640);
  FeatureOptions o;
  o.min_features = 200;
  const ImageFeatures full = ExtractImageFeatures(o, img);
  o.max_image_size_px = 320;
  const ImageFeatures half = ExtractImageFeatures(o, img);
  EXPECT_EQ(half.width, 640);
  // Most half-resolution keypoints have a full-resolution one within 1.5 px.
  int close = 0;
  for (const auto& k : half.keypoints) {
    double best = 1e9;
    for (const auto& m : full.keypoints) best = std::min<double>(best, (k - m).norm());
    close += best < 1.5;
  }
  EXPECT_GT(close, 0.5 * half.size());
}

// Mean offset (full-resolution px) of the keypoints of `a` from their
// nearest neighbour in `b` within 1 px, and how many there are.
Eigen::Vector2d MeanOffset(const ImageFeatures& a, const ImageFeatures& b, int* count) {
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  *count = 0;
  for (const auto& k : a.keypoints) {
    double best = 1.0;
    Eigen::Vector2d d_best = Eigen::Vector2d::Zero();
    for (const auto& m : b.keypoints) {
      const Eigen::Vector2d d = (k - m).cast<double>();
      if (d.norm() < best) {
        best = d.norm();
        d_best = d;
      }
    }
    if (best < 1.0) {
      sum += d_best;
      ++*count;
    }
  }
  return *count ? Eigen::Vector2d(sum / *count) : sum;
}

// Working resolution: a 1024x768 JPEG read at half size by the decoder
// (working 0.197 MP), and the same pixels in memory area-averaged by 1.5 and
// by 2: the keypoints land where the full-resolution ones are, without a
// shift (a pixel-centre slip would show as 0.25-0.5 px).
TEST(Features, WorkingResolutionKeypointsAreFullResolutionPixels) {
  testing::TempDir dir("features_working");
  const cv::Mat img = testing::MakeTexture(1024, 5)(cv::Rect(0, 0, 1024, 768)).clone();
  const std::string path = dir.Join("a.jpg");
  cv::imwrite(path, img, {cv::IMWRITE_JPEG_QUALITY, 97});
  FeatureOptions full_o;
  full_o.working_megapixels = 0;
  full_o.min_features = 2500;
  full_o.max_features = 2500;
  const ImageFeatures full = ExtractImageFeatures(full_o, cv::imread(path, cv::IMREAD_UNCHANGED));
  EXPECT_DOUBLE_EQ(WorkingScale(full_o, 1024, 768), 1.0);

  Scene scene;
  Camera cam;
  cam.width = 1024;
  cam.height = 768;
  cam.fx = cam.fy = 800;
  cam.cx = 512;
  cam.cy = 384;
  scene.cameras[1] = cam;
  Image im;
  im.name = "a.jpg";
  im.path = path;
  im.camera_id = 1;
  scene.images.push_back(im);
  FeatureOptions half_o = full_o;
  half_o.working_megapixels = 1024 * 768 / 4 / 1e6;
  half_o.min_features = half_o.max_features = 1000;
  EXPECT_DOUBLE_EQ(WorkingScale(half_o, 1024, 768), 2.0);
  EXPECT_EQ(DecodeReduction(2.0), 2);
  std::vector<ImageFeatures> decoded;
  const FeatureSummary fs = ExtractFeatures(half_o, scene, "", &decoded);
  EXPECT_NEAR(fs.median_working_megapixels, 1024 * 768 / 4 / 1e6, 1e-9);
  ASSERT_EQ(decoded.size(), 1u);
  EXPECT_EQ(decoded[0].width, 1024);
  EXPECT_EQ(decoded[0].height, 768);

  FeatureOptions third_o = half_o;
  third_o.working_megapixels = 1024 * 768 / 1e6 / (1.5 * 1.5);
  EXPECT_NEAR(WorkingScale(third_o, 1024, 768), 1.5, 1e-9);
  EXPECT_EQ(DecodeReduction(1.5), 1);
  const cv::Mat pixels = cv::imread(path, cv::IMREAD_UNCHANGED);
  for (const ImageFeatures* f : {&decoded[0]}) {
    int n = 0;
    const Eigen::Vector2d bias = MeanOffset(*f, full, &n);
    EXPECT_GT(n, 200);
    std::printf("decoder-reduced by 2: %d keypoints, mean offset %.3f %.3f px\n", n, bias.x(),
                bias.y());
    EXPECT_LT(bias.norm(), 0.06) << "decoder-reduced: " << bias.transpose();
  }
  for (const FeatureOptions& o : {half_o, third_o}) {
    const ImageFeatures f = ExtractImageFeatures(o, pixels);
    EXPECT_EQ(f.width, 1024);
    int n = 0;
    const Eigen::Vector2d bias = MeanOffset(f, full, &n);
    EXPECT_GT(n, 200);
    std::printf("area-averaged to %.3f MP: %d keypoints, mean offset %.3f %.3f px\n",
                o.working_megapixels, n, bias.x(), bias.y());
    EXPECT_LT(bias.norm(), 0.06) << o.working_megapixels << " MP: " << bias.transpose();
    for (const auto& k : f.keypoints) {
      ASSERT_GE(k.x(), -0.5f);
      ASSERT_LT(k.x(), 1023.5f);
    }
  }
}

// A point x of an image is at W-1-x in its 180-degree rotation, so for
// keypoints found in both, x + x' - (W-1) is twice the detector's bias.
// OpenCV 4.6 SIFT alone gives +0.25 px in x and y (opencv#23123).
TEST(Features, DetectorsHaveNoLocalisationBias) {
  const cv::Mat img = Texture(480);
  cv::Mat rotated;
  cv::flip(img, rotated, -1);
  for (FeatureType type : {FeatureType::kSift, FeatureType::kOrb, FeatureType::kAkaze}) {
    FeatureOptions o;
    o.type = type;
    o.min_features = 1500;
    const ImageFeatures a = ExtractImageFeatures(o, img);
    const ImageFeatures b = ExtractImageFeatures(o, rotated);
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    int n = 0;
    for (const auto& k : a.keypoints) {
      for (const auto& m : b.keypoints) {
        const Eigen::Vector2d back(img.cols - 1 - m.x(), img.rows - 1 - m.y());
        const Eigen::Vector2d d = k.cast<double>() - back;
        if (d.norm() < 0.8) {
          sum += d;
          ++n;
          break;
        }
      }
    }
    ASSERT_GT(n, 50) << FeatureTypeName(type);
    const Eigen::Vector2d bias = sum / (2.0 * n);
    EXPECT_LT(std::abs(bias.x()), 0.08) << FeatureTypeName(type) << " bias x " << bias.x();
    EXPECT_LT(std::abs(bias.y()), 0.08) << FeatureTypeName(type) << " bias y " << bias.y();
  }
}

TEST(Features, CacheIsUsedAndInvalidated) {
  testing::TempDir dir("sfm_features");
  Scene scene;
  for (int i = 0; i < 3; ++i) {
    Image im;
    im.image_id = i + 1;
    im.name = "t" + std::to_string(i) + ".png";
    im.path = dir.Join(im.name);
    cv::imwrite(im.path, testing::MakeTexture(256, 20 + i));
    scene.images.push_back(im);
  }
  const std::string cache = dir.Join("work/features");
  FeatureOptions o;
  o.min_features = 200;
  std::vector<ImageFeatures> f1, f2, f3, f4;
  auto s1 = ExtractFeatures(o, scene, cache, &f1);
  EXPECT_EQ(s1.num_extracted, 3);
  EXPECT_EQ(s1.num_cached, 0);
  auto s2 = ExtractFeatures(o, scene, cache, &f2);
  EXPECT_EQ(s2.num_cached, 3);
  ASSERT_EQ(f2[1].size(), f1[1].size());
  EXPECT_EQ(f2[1].keypoints[7], f1[1].keypoints[7]);
  EXPECT_EQ(cv::norm(f2[1].descriptors, f1[1].descriptors, cv::NORM_INF), 0);
  // An option that changes the result invalidates every entry.
  o.sift_contrast_threshold *= 2;
  auto s3 = ExtractFeatures(o, scene, cache, &f3);
  EXPECT_EQ(s3.num_extracted, 3);
  // A changed image file invalidates its own entry only.
  cv::imwrite(scene.images[2].path, testing::MakeTexture(256, 99));
  std::filesystem::last_write_time(
      scene.images[2].path,
      std::filesystem::file_time_type::clock::now() + std::chrono::seconds(5));
  auto s4 = ExtractFeatures(o, scene, cache, &f4);
  EXPECT_EQ(s4.num_cached, 2);
  EXPECT_EQ(s4.num_extracted, 1);
  // A corrupt cache file is recomputed, not trusted.
  for (const auto& e : std::filesystem::directory_iterator(cache)) {
    std::ofstream(e.path(), std::ios::trunc) << "garbage";
    break;
  }
  auto s5 = ExtractFeatures(o, scene, cache, &f4);
  EXPECT_EQ(s5.num_cached, 2);
}

TEST(Features, UnreadableImageIsSkippedWithEmptyFeatures) {
  testing::TempDir dir("sfm_features_bad");
  Scene scene;
  Image im;
  im.name = "broken.jpg";
  im.path = dir.Join(im.name);
  testing::WriteTextFile(im.path, "not a jpeg");
  scene.images.push_back(im);
  std::vector<ImageFeatures> f;
  const auto s = ExtractFeatures(FeatureOptions(), scene, "", &f);
  EXPECT_EQ(s.num_failed, 1);
  EXPECT_EQ(f[0].size(), 0u);
}

TEST(Features, OptionsCheck) {
  FeatureOptions o;
  std::string err;
  EXPECT_TRUE(o.Check(&err));
  o.max_features = 10;
  EXPECT_FALSE(o.Check(&err));
  EXPECT_NE(err.find("max_features"), std::string::npos);
  EXPECT_THROW(FeatureTypeFromName("surf"), Error);
}

}  // namespace
}  // namespace evortho
