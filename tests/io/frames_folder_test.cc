#include "io/frames_folder.h"

#include <gtest/gtest.h>

#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using testing::TempDir;
using testing::WriteTextFile;

std::string ErrorOf(const std::string& dir, const FramesFolderOptions& o = {}) {
  try {
    LoadFramesFolder(dir, o);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Three synthetic gray PNGs and a Kalibr camera.
void MakeSyntheticFolder(const std::string& dir, int n = 3) {
  fs::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    cv::Mat img(60, 80, CV_16UC1, cv::Scalar(1000 * (i + 1)));
    cv::imwrite(dir + "/" + std::to_string(100000 + i).substr(1) + ".png", img);
  }
  WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [70, 70, 40, 30], distortion_model: none, "
      "distortion_coeffs: [], resolution: [80, 60]}\n");
}

TEST(FramesFolder, RealCaliterraExifOnly) {
  const std::string dir = testing::SourceDir() + "/examples/caliterra";
  FramesFolderSummary summary;
  FramesFolderOptions o;
  const Scene scene = LoadFramesFolder(dir, o, &summary);
  EXPECT_EQ(summary.images_found, 20);
  EXPECT_EQ(summary.images_loaded, 20);
  EXPECT_EQ(summary.position_source, "exif");
  EXPECT_EQ(scene.site.utm().Epsg(), 32614);
  ASSERT_EQ(scene.cameras.size(), 1u);
  EXPECT_NEAR(scene.cameras.begin()->second.fx, 726.1, 0.5);
  // Positions lie within a few hundred metres of the site origin.
  for (const auto& im : scene.images) {
    EXPECT_TRUE(im.prior.valid);
    EXPECT_LT(im.prior.position_in_world.head<2>().norm(), 500.0);
  }
}

TEST(FramesFolder, TrackInterpolatedAtFrameTimes16BitGray) {
  TempDir tmp;
  const std::string dir = tmp.Join("frames");
  MakeSyntheticFolder(dir);
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,10.0\n00001.png,10.5\n00002.png,11.0\n");
  WriteTextFile(
      tmp.Join("gnss.csv"),
      "t,lat,lon,alt,h_acc,v_acc\n9,39.95,-75.19,100,0.02,0.05\n12,39.953,-75.19,130,0.02,0.05\n");
  FramesFolderOptions o;
  o.gnss_path = tmp.Join("gnss.csv");
  FramesFolderSummary s;
  const Scene scene = LoadFramesFolder(dir, o, &s);
  ASSERT_EQ(scene.images.size(), 3u);
  EXPECT_DOUBLE_EQ(scene.images[1].t_s, 10.5);
  EXPECT_NEAR(scene.images[1].prior.geodetic.alt_m, 115.0, 1e-9);
  EXPECT_NEAR(scene.images[1].prior.sigma_m.x(), 0.02, 1e-12);
  EXPECT_NEAR(scene.images[1].prior.sigma_m.z(), 0.05, 1e-12);
  EXPECT_EQ(scene.cameras.at(1).width, 80);
  // North-going track: ENU y grows.
  EXPECT_GT(scene.images[2].prior.position_in_world.y(),
            scene.images[0].prior.position_in_world.y() + 100);
}

TEST(FramesFolder, RangeFinderColumnsOfFramesCsv) {
  TempDir tmp;
  const std::string dir = tmp.Join("frames");
  MakeSyntheticFolder(dir);
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n"
                "00002.png,39.9502,-75.19,100\n");
  WriteTextFile(
      dir + "/frames.csv",
      "file,t,range,range_sigma\n00000.png,1,39.5,0.05\n00001.png,2,,\n00002.png,3,41.25,0.125\n");
  const Scene scene = LoadFramesFolder(dir, {});
  ASSERT_EQ(scene.images.size(), 3u);
  EXPECT_TRUE(scene.images[0].HasRange());
  EXPECT_DOUBLE_EQ(scene.images[0].range_m, 39.5);
  EXPECT_DOUBLE_EQ(scene.images[0].range_sigma_m, 0.05);
  EXPECT_FALSE(scene.images[1].HasRange());  // empty cell: no reading
  EXPECT_DOUBLE_EQ(scene.images[2].range_sigma_m, 0.125);
  // Without the columns: no ranges.
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,1\n00001.png,2\n00002.png,3\n");
  EXPECT_FALSE(LoadFramesFolder(dir, {}).images[0].HasRange());
  // Errors name the file and the cell.
  WriteTextFile(dir + "/frames.csv", "file,t,range\n00000.png,1,39\n");
  EXPECT_NE(ErrorOf(dir).find("range_sigma"), std::string::npos) << ErrorOf(dir);
  WriteTextFile(dir + "/frames.csv", "file,t,range,range_sigma\n00000.png,1,-3,0.1\n");
  EXPECT_NE(ErrorOf(dir).find("range must be a positive distance"), std::string::npos)
      << ErrorOf(dir);
  EXPECT_NE(ErrorOf(dir).find("frames.csv"), std::string::npos) << ErrorOf(dir);
  WriteTextFile(dir + "/frames.csv", "file,t,range,range_sigma\n00000.png,1,40,\n");
  EXPECT_NE(ErrorOf(dir).find("range_sigma must be a positive"), std::string::npos) << ErrorOf(dir);
  WriteTextFile(dir + "/frames.csv", "file,t,range,range_sigma\n00000.png,1,inf,0.1\n");
  EXPECT_NE(ErrorOf(dir).find("NaN or infinite"), std::string::npos) << ErrorOf(dir);
}

TEST(FramesFolder, GeoCsvInFolderIsUsedWithoutGnssOption) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir, 2);
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n");
  FramesFolderSummary s;
  const Scene scene = LoadFramesFolder(dir, {}, &s);
  EXPECT_EQ(scene.images.size(), 2u);
  EXPECT_NE(s.position_source.find("geo.csv"), std::string::npos);
}

TEST(FramesFolder, ErrorCases) {
  TempDir tmp;
  EXPECT_NE(ErrorOf(tmp.Join("missing")).find("not found"), std::string::npos);
  fs::create_directories(tmp.Join("empty"));
  EXPECT_NE(ErrorOf(tmp.Join("empty")).find("no images"), std::string::npos);

  // Synthetic PNGs carry no GPS and no --gnss: error naming the folder.
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir);
  const std::string nogps = ErrorOf(dir);
  EXPECT_NE(nogps.find("no EXIF GPS"), std::string::npos) << nogps;

  // Track without frames.csv.
  WriteTextFile(tmp.Join("gnss.csv"), "t,lat,lon,alt\n0,39.95,-75.19,100\n5,39.96,-75.19,100\n");
  FramesFolderOptions o;
  o.gnss_path = tmp.Join("gnss.csv");
  EXPECT_NE(ErrorOf(dir, o).find("frames.csv"), std::string::npos);

  // Frame outside the GNSS time range names the frame.
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,1\n00001.png,2\n00002.png,7\n");
  const std::string outside = ErrorOf(dir, o);
  EXPECT_NE(outside.find("00002.png"), std::string::npos) << outside;
  EXPECT_NE(outside.find("outside the GNSS time range"), std::string::npos) << outside;

  // Non-monotonic time and NaN in frames.csv.
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,1\n00001.png,1\n00002.png,3\n");
  EXPECT_NE(ErrorOf(dir, o).find("line 3"), std::string::npos);
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,nan\n");
  EXPECT_NE(ErrorOf(dir, o).find("NaN"), std::string::npos);
  // Missing column.
  WriteTextFile(dir + "/frames.csv", "file,time\n00000.png,1\n");
  EXPECT_NE(ErrorOf(dir, o).find("'t'"), std::string::npos);
  // Listed file absent.
  WriteTextFile(dir + "/frames.csv", "file,t\nnope.png,1\n");
  EXPECT_NE(ErrorOf(dir, o).find("nope.png"), std::string::npos);
}

TEST(FramesFolder, CorruptImageSkippedOrStrictError) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir);
  WriteTextFile(dir + "/00003.png", "this is not a png");
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n"
                "00002.png,39.9502,-75.19,100\n00003.png,39.9503,-75.19,100\n");
  FramesFolderSummary s;
  const Scene scene = LoadFramesFolder(dir, {}, &s);
  EXPECT_EQ(s.images_found, 4);
  EXPECT_EQ(scene.images.size(), 3u);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_NE(s.skipped[0].find("00003.png"), std::string::npos);
  FramesFolderOptions strict;
  strict.strict = true;
  const std::string err = ErrorOf(dir, strict);
  EXPECT_NE(err.find("00003.png"), std::string::npos) << err;
}

TEST(FramesFolder, MixedBitDepthsAreAnErrorNamingTheFile) {
  // One folder, one depth: the mosaic keeps it (docs/formats.md).
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir);  // 16-bit
  cv::imwrite(dir + "/00003.png", cv::Mat(60, 80, CV_8UC1, cv::Scalar(90)));
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n"
                "00002.png,39.9502,-75.19,100\n00003.png,39.9503,-75.19,100\n");
  for (bool verify : {true, false}) {
    FramesFolderOptions o;
    o.verify_pixels = verify;  // decoded, or from the header alone
    const std::string err = ErrorOf(dir, o);
    EXPECT_NE(err.find("00003.png"), std::string::npos) << err;
    EXPECT_NE(err.find("mixed bit depths"), std::string::npos) << err;
    EXPECT_NE(err.find("8-bit"), std::string::npos) << err;
  }
  // The 16-bit frames alone load.
  fs::remove(dir + "/00003.png");
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n"
                "00002.png,39.9502,-75.19,100\n");
  EXPECT_EQ(LoadFramesFolder(dir, {}).images.size(), 3u);
}

TEST(FramesFolder, CalibrationSizeMismatchIsReported) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir, 2);
  WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [70, 70, 40, 30], resolution: [640, 480]}\n");
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n");
  FramesFolderOptions strict;
  strict.strict = true;
  const std::string err = ErrorOf(dir, strict);
  EXPECT_NE(err.find("resolution"), std::string::npos) << err;
}

TEST(FramesFolder, CalibrationSizeMismatchNamesTheCameraFile) {
  // Without --strict every image is skipped; the error used to be a false
  // "images have no EXIF GPS position".
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir, 2);
  WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [70, 70, 40, 30], resolution: [640, 480]}\n");
  const std::string err = ErrorOf(dir);
  EXPECT_NE(err.find("camera.yaml"), std::string::npos) << err;
  EXPECT_NE(err.find("differs from the calibration's resolution 640x480"), std::string::npos)
      << err;
  EXPECT_EQ(err.find("EXIF GPS"), std::string::npos) << err;
}

TEST(FramesFolder, ImageListedTwiceInFramesCsv) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir, 2);
  WriteTextFile(dir + "/frames.csv", "file,t\n00000.png,1\n00001.png,2\n00000.png,3\n");
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.9501,-75.19,100\n");
  const std::string err = ErrorOf(dir);
  EXPECT_NE(err.find("frames.csv"), std::string::npos) << err;
  EXPECT_NE(err.find("00000.png is listed twice"), std::string::npos) << err;
}

TEST(FramesFolder, TruncatedJpegSkippedWithWarningOrStrictError) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  fs::create_directories(dir);
  cv::Mat img(120, 160, CV_8UC3);
  cv::RNG(3).fill(img, cv::RNG::UNIFORM, 0, 256);
  std::string geo = "file,lat,lon,alt\n";
  for (int i = 0; i < 3; ++i) {
    const std::string name = "im" + std::to_string(i) + ".jpg";
    cv::imwrite(dir + "/" + name, img);
    geo += name + ",39.95,-75.19" + std::to_string(i) + ",100\n";
  }
  WriteTextFile(dir + "/geo.csv", geo);
  WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [140, 140, 80, 60], resolution: [160, 120]}\n");
  const std::string bytes = testing::ReadTextFile(dir + "/im1.jpg");
  WriteTextFile(dir + "/im1.jpg", bytes.substr(0, bytes.size() / 2));
  FramesFolderSummary s;
  const Scene scene = LoadFramesFolder(dir, {}, &s);
  EXPECT_EQ(scene.images.size(), 2u);
  ASSERT_EQ(s.skipped.size(), 1u);
  EXPECT_NE(s.skipped[0].find("im1.jpg: truncated JPEG"), std::string::npos) << s.skipped[0];
  FramesFolderOptions strict;
  strict.strict = true;
  const std::string err = ErrorOf(dir, strict);
  EXPECT_NE(err.find("im1.jpg"), std::string::npos) << err;
  EXPECT_NE(err.find("truncated JPEG"), std::string::npos) << err;
}

TEST(FramesFolder, CamerasAllAtOnePositionWarnOrStrictError) {
  TempDir tmp;
  const std::string dir = tmp.Join("f");
  MakeSyntheticFolder(dir, 3);
  WriteTextFile(dir + "/geo.csv",
                "file,lat,lon,alt\n00000.png,39.95,-75.19,100\n00001.png,39.95,-75.19,100\n"
                "00002.png,39.95,-75.19,100\n");
  EXPECT_EQ(LoadFramesFolder(dir, {}).images.size(), 3u);  // a warning
  FramesFolderOptions strict;
  strict.strict = true;
  const std::string err = ErrorOf(dir, strict);
  EXPECT_NE(err.find("geo.csv"), std::string::npos) << err;
  EXPECT_NE(err.find("camera positions lie within"), std::string::npos) << err;
}

}  // namespace
}  // namespace evortho
