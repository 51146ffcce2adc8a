// Real data: 22 consecutive NIR photos of the seneca fixed-wing survey (CC0,
// examples/seneca/README.md): two adjacent lines flown north-east and the
// leg flown south-west between them, over low-texture fields, EXIF GPS only.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>

#include "io/frames_folder.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/reconstruction.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

TEST(SenecaSubset, RegistersTwoLinesAndTheLegBetween) {
  const std::string src = testing::SourceDir() + "/examples/seneca";
  if (!std::filesystem::exists(src)) GTEST_SKIP() << "examples/seneca is absent";
  Scene scene = LoadFramesFolder(src, FramesFolderOptions());
  ASSERT_EQ(scene.images.size(), 22u);
  DirectGeoreference(DirectGeorefOptions(), &scene);
  const SfmSummary s = RunSfm(SfmOptions(), &scene);  // the defaults of build
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_EQ(s.num_registered, 22);
  EXPECT_LT(s.rmse_px, 1.0);
  for (const auto& im : scene.images)
    EXPECT_EQ(im.pose_source, PoseSource::kSfm) << im.name << " not registered";

  // GNSS-consistent layout: horizontal baselines between the SfM centres
  // agree with the EXIF GPS baselines (the three legs are up to 170 m
  // apart, so a folded or rotated strip shows here).
  std::vector<double> ratio, misfit;
  for (size_t i = 0; i < scene.images.size(); ++i)
    for (size_t j = i + 1; j < scene.images.size(); ++j) {
      const auto& a = scene.images[i];
      const auto& b = scene.images[j];
      const Eigen::Vector2d sfm =
          (CenterInWorld(b.cam_from_world) - CenterInWorld(a.cam_from_world)).head<2>();
      const Eigen::Vector2d gnss =
          (b.prior.position_in_world - a.prior.position_in_world).head<2>();
      if (gnss.norm() < 50) continue;
      ratio.push_back(sfm.norm() / gnss.norm());
      misfit.push_back((sfm - gnss).norm());
    }
  ASSERT_GT(ratio.size(), 100u);
  EXPECT_NEAR(Median(ratio), 1.0, 0.05);
  EXPECT_LT(Median(misfit), 10.0);
  EXPECT_LT(s.gnss_rms_h_m, 10.0);

  // The camera is fixed to the airframe: the south-west leg looks the
  // other way round, its image x axis turned about 180 deg in heading
  // against the lines' (nadir photos, so the axis is nearly horizontal).
  auto heading_deg = [&](const Image& im) {
    const Eigen::Vector3d x = im.cam_from_world.rotation.toRotationMatrix().transpose().col(0);
    return std::atan2(x.x(), x.y()) * 180.0 / M_PI;  // from north, clockwise
  };
  auto image = [&](const std::string& name) -> const Image& {
    for (const auto& im : scene.images)
      if (im.name == name) return im;
    ADD_FAILURE() << name << " missing";
    return scene.images.front();
  };
  const double line = heading_deg(image("IMG_0465.jpg"));
  const double leg = heading_deg(image("IMG_0471.jpg"));
  double turn = std::fmod(std::abs(leg - line), 360.0);
  if (turn > 180) turn = 360 - turn;
  EXPECT_NEAR(turn, 180.0, 25.0);
  // Flying height above the fitted ground, for the record.
  std::vector<double> agl;
  for (const auto& im : scene.images)
    agl.push_back(CenterInWorld(im.cam_from_world).z() - *scene.ground_up_m);
  RecordProperty("median_agl_m", std::to_string(Median(agl)));
  std::printf(
      "seneca subset: %d/22, RMSE %.3f px, %d points, GNSS h %.2f m, baseline "
      "ratio %.3f, misfit %.2f m, turn %.1f deg, AGL %.1f m\n",
      s.num_registered, s.rmse_px, s.num_points, s.gnss_rms_h_m, Median(ratio), Median(misfit),
      turn, Median(agl));
}

}  // namespace
}  // namespace evortho
