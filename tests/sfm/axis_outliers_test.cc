#include "sfm/axis_outliers.h"

#include <gtest/gtest.h>

#include "core/attitude.h"

namespace evortho {
namespace {

// `n` images of camera 1 looking nadir (pitch -90) with small tilts, image
// `odd` pitched up to -90 + odd_deg.
Scene MakeScene(int n, int odd, double odd_deg) {
  Scene scene;
  for (int i = 0; i < n; ++i) {
    Image im;
    im.name = "img_" + std::to_string(i);
    im.camera_id = 1;
    Attitude att{90.0, -90.0 + (i % 3 - 1) * 1.0 + (i == odd ? odd_deg : 0.0), 0};
    const Eigen::Quaterniond q(WorldFromCamRotation(att).transpose());
    const Eigen::Vector3d c(5.0 * i, 0, 40);
    im.cam_from_world = Rigid3d(q, -(q * c));
    scene.images.push_back(im);
  }
  return scene;
}

TEST(RejectAxisOutliers, AnImageLookingSidewaysIsUnregistered) {
  const Scene scene = MakeScene(8, 3, 50);
  std::vector<char> registered(8, 1);
  RegistrationLog log;
  EXPECT_EQ(RejectAxisOutliers(30, scene, &registered, &log), 1);
  EXPECT_EQ(registered, (std::vector<char>{1, 1, 1, 0, 1, 1, 1, 1}));
  ASSERT_EQ(log.decided.count(3), 1u);
  EXPECT_EQ(log.decided.at(3).first, UnregisteredReason::kAxisOutlier);
  // About 49 deg off nadir, the median axis within 1 deg of nadir.
  const double deviation = std::stod(log.decided.at(3).second);
  EXPECT_GT(deviation, 46);
  EXPECT_LT(deviation, 52);
}

TEST(RejectAxisOutliers, WithinTheLimitOrTooFewImagesNothingChanges) {
  std::vector<char> registered(8, 1);
  RegistrationLog log;
  EXPECT_EQ(RejectAxisOutliers(30, MakeScene(8, 3, 20), &registered, &log), 0);
  const Scene few = MakeScene(4, 1, 60);  // a camera with 4 images is not checked
  std::vector<char> four(4, 1);
  EXPECT_EQ(RejectAxisOutliers(30, few, &four, &log), 0);
  EXPECT_TRUE(log.decided.empty());
  // Unregistered images neither count towards the median nor are checked.
  const Scene scene = MakeScene(8, 3, 50);
  std::vector<char> some = {1, 1, 1, 0, 1, 1, 1, 1};
  EXPECT_EQ(RejectAxisOutliers(30, scene, &some, &log), 0);
}

}  // namespace
}  // namespace evortho
