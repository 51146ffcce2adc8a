#include "sfm/matching.h"

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "sfm/initialization.h"
#include "sfm/pair_selection.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TEST(Matching, VerifiesOverlappingPairWithTrueHomography) {
  testing::SyntheticSurvey s;
  s.per_strip = 3;
  s.strips = 1;
  std::vector<Rigid3d> truth;
  const Scene scene = testing::RenderSurvey(s, &truth);
  FeatureOptions fo;
  const ImageFeatures a = ExtractImageFeatures(fo, scene.images[0].pixels);
  const ImageFeatures b = ExtractImageFeatures(fo, scene.images[1].pixels);
  MatchingOptions mo;
  const auto putative = MatchDescriptors(mo, a, b);
  const TwoViewGeometry g = VerifyMatches(mo, a, b, putative);
  ASSERT_TRUE(g.verified());
  EXPECT_GT(g.inliers.size(), 100u);
  // Every inlier agrees with the true plane homography (ground z = 0).
  const Camera& cam = scene.cameras.at(1);
  int good = 0;
  for (const auto& m : g.inliers) {
    const Eigen::Vector2d pa = a.keypoints[m.first].cast<double>();
    // Ray from camera a hits z = 0; project into camera b.
    const Rigid3d world_from_a = truth[0].Inverse();
    const Eigen::Vector3d dir = world_from_a.rotation * cam.CamFromImg(pa);
    const Eigen::Vector3d c = world_from_a.translation;
    const Eigen::Vector3d X = c - c.z() / dir.z() * dir;
    const Eigen::Vector2d pb = cam.ImgFromCam(truth[1] * X);
    good += (pb - b.keypoints[m.second].cast<double>()).norm() < 2.0;
  }
  EXPECT_GT(good, 0.97 * g.inliers.size());
}

TEST(Matching, RejectsUnrelatedImages) {
  const cv::Mat x = testing::MakeTexture(400, 1), y = testing::MakeTexture(400, 2);
  FeatureOptions fo;
  MatchingOptions mo;
  const ImageFeatures a = ExtractImageFeatures(fo, x), b = ExtractImageFeatures(fo, y);
  EXPECT_FALSE(VerifyMatches(mo, a, b, MatchDescriptors(mo, a, b)).verified());
}

TEST(Matching, BinaryDescriptorsUseLsh) {
  const cv::Mat x = testing::MakeTexture(400, 1);
  cv::Mat y;
  cv::Mat rot = cv::getRotationMatrix2D(cv::Point2f(200, 200), 10, 1.0);
  cv::warpAffine(x, y, rot, x.size());
  FeatureOptions fo;
  fo.type = FeatureType::kOrb;
  MatchingOptions mo;
  const ImageFeatures a = ExtractImageFeatures(fo, x), b = ExtractImageFeatures(fo, y);
  const TwoViewGeometry g = VerifyMatches(mo, a, b, MatchDescriptors(mo, a, b));
  ASSERT_TRUE(g.verified());
  EXPECT_GT(g.inliers.size(), 50u);
}

TEST(Initialization, LayoutRecoversHeadingCentreAndHeight) {
  testing::SyntheticSurvey s;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  std::vector<ImageFeatures> features;
  ExtractFeatures(FeatureOptions(), scene, "", &features);
  const auto pairs = SelectPairs(PairSelectionOptions(), scene);
  const auto geoms = MatchPairs(MatchingOptions(), features, pairs);
  // GNSS 1 m noise: the layout must do better than GNSS alone in relative terms.
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1.0);
  for (auto& im : scene.images) im.prior.position_in_world += Eigen::Vector3d(n(rng), n(rng), n(rng));
  std::vector<char> init;
  const auto summary = InitializePoses(InitializationOptions(), features, geoms, &scene, &init);
  EXPECT_EQ(summary.num_initialized, static_cast<int>(scene.images.size()));
  EXPECT_NEAR(summary.median_height_m, s.height_m, 0.1 * s.height_m);
  EXPECT_NEAR(summary.ground_up_m, 0.0, 2.0);
  for (size_t i = 0; i < truth.size(); ++i) {
    ASSERT_TRUE(init[i]);
    const Eigen::Vector3d c = CenterInWorld(scene.images[i].cam_from_world);
    EXPECT_LT((c - CenterInWorld(truth[i])).head<2>().norm(), 3.0) << i;
    EXPECT_LT(RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation), 5.0) << i;
  }
}

TEST(Initialization, NadirRotationLooksDownWithImageTopAtHeading) {
  const Eigen::Matrix3d r = NadirWorldFromCam(90);  // image top towards east
  EXPECT_NEAR(r.col(2).z(), -1.0, 1e-12);
  EXPECT_NEAR((-r.col(1)).x(), 1.0, 1e-12);
}

}  // namespace
}  // namespace evortho
