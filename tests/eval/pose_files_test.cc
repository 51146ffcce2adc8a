// eval-poses from files (eval/pose_files.h): a frames folder and two pose
// files whose centres differ by a known offset.
#include "eval/pose_files.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "core/geodesy.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
using testing::TempDir;
using testing::WriteTextFile;

// Four gray frames with a Kalibr camera and a per-image geo.csv.
std::string MakeFrames(const TempDir& tmp) {
  const std::string dir = tmp.Join("frames");
  std::filesystem::create_directories(dir);
  std::string geo = "file,lat,lon,alt\n";
  for (int i = 0; i < 4; ++i) {
    const std::string name = "f" + std::to_string(i) + ".png";
    cv::imwrite(dir + "/" + name, cv::Mat(60, 80, CV_8UC1, cv::Scalar(40 * i)));
    geo += name + ",39.95," + std::to_string(-75.19 + 1e-4 * i) + ",100\n";
  }
  WriteTextFile(dir + "/geo.csv", geo);
  WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [70, 70, 40, 30], distortion_model: none, "
      "distortion_coeffs: [], resolution: [80, 60]}\n");
  return dir;
}

// Poses on a 10 m zigzag 50 m up, offset (east, north, up) from it; nadir.
std::string PosesCsv(const Eigen::Vector3d& offset) {
  const SiteFrame site(Geodetic{39.95, -75.19, 100});
  const Eigen::Vector3d o = site.UtmFromGeodetic(site.origin());
  std::string csv = "file,easting,northing,up,qw,qx,qy,qz\n";
  for (int i = 0; i < 4; ++i) {
    char row[256];
    std::snprintf(row, sizeof(row), "f%d.png,%.4f,%.4f,%.4f,0,1,0,0\n", i,
                  o.x() + 10 * i + offset.x(), o.y() + 5 * (i % 2) + offset.y(),
                  o.z() + 50 + offset.z());
    csv += row;
  }
  return csv;
}

TEST(PoseFiles, MeasuresAKnownOffsetAndWritesItsJson) {
  TempDir tmp("pose_files");
  const std::string frames = MakeFrames(tmp);
  WriteTextFile(tmp.Join("truth.csv"), PosesCsv({0, 0, 0}));
  WriteTextFile(tmp.Join("est.csv"), PosesCsv({0.6, 0, -0.8}));  // 1 m off
  PoseFilesOptions options;
  const PoseFilesSummary s =
      EvaluatePoseFiles(options, frames, tmp.Join("est.csv"), tmp.Join("truth.csv"));
  EXPECT_EQ(s.num_images, 4);
  EXPECT_EQ(s.estimated.num_matched, 4);
  EXPECT_EQ(s.truth.num_matched, 4);
  EXPECT_EQ(s.eval.num_compared, 4);
  EXPECT_NEAR(s.eval.absolute.centre_rmse_m, 1.0, 1e-3);
  EXPECT_NEAR(s.eval.absolute.horizontal_rmse_m, 0.6, 1e-3);
  EXPECT_NEAR(s.eval.absolute.height_bias_m, -0.8, 1e-3);
  // Same attitudes; the UTM -> ENU rotation differs by ~1e-5 deg per metre.
  EXPECT_NEAR(s.eval.absolute.rotation_max_deg, 0, 1e-4);
  EXPECT_FALSE(s.eval.aligned);
  const nlohmann::json j = PoseEvalJson(s.eval);
  EXPECT_EQ(j["compared"], 4);
  EXPECT_NEAR(j["absolute"]["centre_rmse_m"].get<double>(), 1.0, 1e-3);
  EXPECT_EQ(j["absolute"]["per_image"].size(), 4u);
  EXPECT_EQ(j["similarity"], false);
  EXPECT_FALSE(j.contains("after_similarity"));

  // After a similarity the offset is gone.
  options.eval.align_similarity = true;
  const PoseFilesSummary a =
      EvaluatePoseFiles(options, frames, tmp.Join("est.csv"), tmp.Join("truth.csv"));
  ASSERT_TRUE(a.eval.aligned);
  EXPECT_LT(a.eval.after_similarity.centre_rmse_m, 1e-3);
  EXPECT_TRUE(PoseEvalJson(a.eval).contains("after_similarity"));
}

}  // namespace
}  // namespace evortho
