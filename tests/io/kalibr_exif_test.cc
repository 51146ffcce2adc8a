#include <gtest/gtest.h>

#include "core/error.h"
#include "io/exif.h"
#include "io/kalibr.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(Kalibr, ParsesCamchainWithExtrinsics) {
  const std::string text = R"(
cam0:
  camera_model: pinhole
  intrinsics: [1030.5, 1029.1, 640.2, 360.7]
  distortion_model: radtan
  distortion_coeffs: [-0.1, 0.02, 0.001, -0.002]
  resolution: [1280, 720]
  rostopic: /prophesee/left/events
cam1:
  T_cn_cnm1:
  - [0.9998, -0.0175, 0.0, 0.05]
  - [0.0175, 0.9998, 0.0, 0.01]
  - [0.0, 0.0, 1.0, 0.0]
  - [0.0, 0.0, 0.0, 1.0]
  camera_model: pinhole
  intrinsics: [1500, 1500, 1024, 768]
  distortion_model: equidistant
  distortion_coeffs: [0.01, 0.0, 0.0, 0.0]
  resolution: [2048, 1536]
)";
  const auto cams = ParseKalibrCamchain(text, "calib.yaml");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_DOUBLE_EQ(cams[0].camera.fx, 1030.5);
  EXPECT_DOUBLE_EQ(cams[0].camera.cy, 360.7);
  EXPECT_EQ(cams[0].camera.distortion, DistortionModel::kRadTan);
  EXPECT_DOUBLE_EQ(cams[0].camera.coeffs[3], -0.002);
  EXPECT_EQ(cams[0].camera.width, 1280);
  EXPECT_FALSE(cams[0].cn_from_cnm1);
  ASSERT_TRUE(cams[1].cn_from_cnm1);
  EXPECT_NEAR(cams[1].cn_from_cnm1->translation.x(), 0.05, 1e-12);
  EXPECT_EQ(cams[1].camera.distortion, DistortionModel::kEquidistant);
}

TEST(Kalibr, WriteReadRoundTrip) {
  testing::TempDir dir;
  KalibrCamera a;
  a.camera = PinholeFromFov(640, 480, 64);
  a.camera.distortion = DistortionModel::kRadTan;
  a.camera.coeffs = {0.1, -0.01, 0.0005, 0.0003};
  KalibrCamera b;
  b.camera = PinholeFromFov(800, 600, 71);
  b.cn_from_cnm1 = Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(0.017, Eigen::Vector3d::UnitZ())),
                           Eigen::Vector3d(0.04, -0.01, 0.002));
  WriteKalibrCamchain(dir.Join("c.yaml"), {a, b});
  const auto back = ReadKalibrCamchain(dir.Join("c.yaml"));
  ASSERT_EQ(back.size(), 2u);
  EXPECT_DOUBLE_EQ(back[0].camera.fx, a.camera.fx);
  EXPECT_DOUBLE_EQ(back[0].camera.coeffs[2], 0.0005);
  ASSERT_TRUE(back[1].cn_from_cnm1);
  EXPECT_LT((back[1].cn_from_cnm1->ToMatrix() - b.cn_from_cnm1->ToMatrix()).norm(), 1e-12);
}

TEST(Kalibr, BadFieldsNameTheKey) {
  auto expect = [](const std::string& text, const std::string& needle) {
    try {
      ParseKalibrCamchain(text, "cam.yaml");
      FAIL() << "no error for: " << text;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("cam.yaml"), std::string::npos) << e.what();
    }
  };
  expect("cam0: {camera_model: pinhole, intrinsics: [1, 2, 3], resolution: [10, 10]}",
         "cam0.intrinsics");
  expect("cam0: {camera_model: omni, intrinsics: [1, 2, 3, 4], resolution: [10, 10]}",
         "camera_model");
  expect(
      "cam0: {intrinsics: [1, 2, 3, 4], resolution: [10, 10], distortion_model: fov, "
      "distortion_coeffs: [1]}",
      "distortion_model");
  expect("cam0: {intrinsics: [-1, 2, 3, 4], resolution: [10, 10]}", "focal");
  // Found by fuzzing: a resolution beyond int was cast (undefined behaviour).
  expect("cam0: {intrinsics: [1, 2, 3, 4], resolution: [6.7e97, 10]}", "cam0.resolution");
  expect("cam0: {intrinsics: [1, 2, 3, 4], resolution: [10.5, 10]}", "cam0.resolution");
  expect("cam0: {intrinsics: [1, 2, 3, 4], resolution: [10, 0]}", "cam0.resolution");
  expect("foo: 1", "cam0");
  expect("cam0: [", "YAML");
}

TEST(Exif, ParsesRationals) {
  EXPECT_NEAR(*ParseExifDms("(30) (10) (16.404)"), 30 + 10 / 60.0 + 16.404 / 3600.0, 1e-12);
  EXPECT_NEAR(*ParseExifNumber("(317.3)"), 317.3, 1e-12);
  EXPECT_FALSE(ParseExifNumber("()"));
}

// Real image from caliterra (examples/caliterra, CC0): values read with gdalinfo.
TEST(Exif, ReadsCaliterraGpsAndFocal) {
  const std::string path = testing::SourceDir() + "/examples/caliterra/IMG_9362.jpg";
  const ExifInfo e = ReadExif(path);
  EXPECT_EQ(e.width, 1000);
  EXPECT_EQ(e.height, 750);
  EXPECT_EQ(e.make, "Canon");
  ASSERT_TRUE(e.gps);
  EXPECT_GT(e.gps->lat_deg, 30.1);
  EXPECT_LT(e.gps->lat_deg, 30.2);
  EXPECT_LT(e.gps->lon_deg, -98.0);  // West is negative
  EXPECT_GT(e.gps->alt_m, 300);
  const auto f = FocalLengthPixels(e);
  ASSERT_TRUE(f);
  EXPECT_NEAR(*f, 4.5 * 4098.36 / 25.4, 0.01);  // ≈ 726 px (data README)
  ASSERT_TRUE(e.t_s);
}

TEST(Exif, MissingAndCorruptFiles) {
  testing::TempDir dir;
  EXPECT_THROW(ReadExif(dir.Join("none.jpg")), Error);
  testing::WriteTextFile(dir.Join("bad.jpg"), "not a jpeg at all");
  EXPECT_THROW(ReadExif(dir.Join("bad.jpg")), Error);
}

}  // namespace
}  // namespace evortho
