// Real data: a subset of OpenDroneMap's caliterra (CC0), the consecutive
// level-flight images in examples/caliterra (see its LICENCE note).
#include <filesystem>

#include <gtest/gtest.h>

#include "io/frames_folder.h"
#include "sfm/direct_georeferencing.h"
#include "sfm/reconstruction.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(CaliterraSubset, RegistersLevelFlightImages) {
  const std::string src = testing::SourceDir() + "/examples/caliterra";
  if (!std::filesystem::exists(src)) GTEST_SKIP() << "examples/caliterra is absent";
  // 10 consecutive images keep the test fast.
  testing::TempDir dir("sfm_caliterra");
  std::vector<std::string> names;
  for (const auto& e : std::filesystem::directory_iterator(src))
    if (e.path().extension() == ".jpg" || e.path().extension() == ".JPG")
      names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  ASSERT_GE(names.size(), 10u);
  names.resize(10);
  for (const auto& n : names) std::filesystem::copy_file(src + "/" + n, dir.Join(n));
  Scene scene = LoadFramesFolder(dir.path(), FramesFolderOptions());
  ASSERT_EQ(scene.images.size(), 10u);
  DirectGeoreference(DirectGeorefOptions(), &scene);
  SfmOptions o;
  o.features.max_features = 2000;  // speed; the full set uses the default
  const SfmSummary s = RunSfm(o, &scene);
  ASSERT_TRUE(s.success) << s.message;
  EXPECT_GE(s.num_registered, 9);
  EXPECT_LT(s.rmse_px, 1.0);
  EXPECT_GT(s.num_points, 2000);
  // Flying height about 50 m above the ground (data README).
  double agl = 0;
  int n = 0;
  for (const auto& im : scene.images)
    if (im.pose_source == PoseSource::kSfm) {
      agl += CenterInWorld(im.cam_from_world).z() - *scene.ground_up_m;
      ++n;
    }
  EXPECT_NEAR(agl / n, 50.0, 12.0);
}

}  // namespace
}  // namespace evortho
