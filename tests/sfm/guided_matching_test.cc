#include "sfm/guided_matching.h"

#include <random>

#include <gtest/gtest.h>

#include "sfm/reconstruction.h"

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// Pixel of image b that sees the ground point (z = 0) under pixel pa of a.
Eigen::Vector2d TrueTransfer(const Camera& cam, const Rigid3d& a, const Rigid3d& b,
                             const Eigen::Vector2d& pa) {
  const Rigid3d world_from_a = a.Inverse();
  const Eigen::Vector3d dir = world_from_a.rotation * cam.CamFromImg(pa);
  const Eigen::Vector3d c = world_from_a.translation;
  return cam.ImgFromCam(b * (c - c.z() / dir.z() * dir));
}

// Direct poses: the truth moved `offset_m` and turned `turn_deg` about a
// horizontal axis (GNSS and IMU errors).
Rigid3d Perturbed(const Rigid3d& truth, const Eigen::Vector3d& offset_m, double turn_deg) {
  const Eigen::Quaterniond q =
      truth.rotation * Eigen::Quaterniond(Eigen::AngleAxisd(turn_deg * M_PI / 180,
                                                            Eigen::Vector3d(1, 1, 0).normalized()));
  const Eigen::Vector3d c = CenterInWorld(truth) + offset_m;
  return Rigid3d(q, -(q * c));
}

// Guided options for direct poses good to 0.3 m and 1 deg (RTK + IMU).
GuidedMatchingOptions RtkImuOptions() {
  GuidedMatchingOptions o;
  o.prior_position_sigma_m = 0.3;
  o.prior_attitude_sigma_deg = 1.0;
  return o;
}

// A ground of one 128-texel tile repeated (every 58 image px): over the
// whole image every keypoint has ~50 twins and the ratio test rejects the
// true match; in the band the direct poses predict it has none.
TEST(GuidedMatching, RecoversAPairOverRepetitiveGroundThatUnguidedMatchingLoses) {
  testing::SyntheticSurvey s;
  s.strips = 1;
  s.per_strip = 2;
  s.tile_px = 128;
  s.tilt_deg = 0.5;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const Camera& cam = scene.cameras.at(1);
  FeatureOptions fo;
  const ImageFeatures a = ExtractImageFeatures(fo, scene.images[0].pixels);
  const ImageFeatures b = ExtractImageFeatures(fo, scene.images[1].pixels);
  ASSERT_GT(a.size(), 500u);
  MatchingOptions mo;
  MatchStageCounts unguided_counts;
  const auto putative = MatchDescriptors(mo, a, b, &unguided_counts);
  const TwoViewGeometry unguided = VerifyMatches(mo, a, b, putative);
  EXPECT_FALSE(unguided.verified()) << unguided.inliers.size() << " inliers of " << putative.size();

  scene.images[0].cam_from_world = Perturbed(truth[0], Eigen::Vector3d(0.2, -0.1, 0.3), 0.5);
  scene.images[1].cam_from_world = Perturbed(truth[1], Eigen::Vector3d(-0.1, 0.2, -0.2), -0.5);
  for (auto& im : scene.images) im.pose_source = PoseSource::kDirect;
  const GuidedMatchingOptions go = RtkImuOptions();
  PairPrediction prediction;
  ASSERT_TRUE(PriorPrediction(go, scene, 0, 1, 0.0, &prediction));
  EXPECT_LT(prediction.band_px, 0.5 * 58);
  EXPECT_GT(PredictedOverlap(prediction), 0.6);
  GuidedMatchCounts counts;
  const TwoViewGeometry g = MatchGuided(go, mo, a, b, prediction, &counts);
  ASSERT_TRUE(g.verified());
  EXPECT_GT(g.inliers.size(), 300u);
  EXPECT_GT(counts.final_counts.mutual, 3 * unguided_counts.mutual);
  int good = 0;
  for (const auto& [i, j] : g.inliers)
    good += (TrueTransfer(cam, truth[0], truth[1], a.keypoints[i].cast<double>()) -
             b.keypoints[j].cast<double>())
                .norm() < 2.0;
  EXPECT_GT(good, 0.95 * g.inliers.size()) << "inliers on the true ground homography";
}

// Direct poses metres and degrees off (consumer GNSS, heading from image
// motion): a wide band, matched coarse to fine. The fine pass keeps more
// inliers than the coarse subset, all of them true.
TEST(GuidedMatching, WideBandIsMatchedCoarseToFine) {
  testing::SyntheticSurvey s;
  s.strips = 1;
  s.per_strip = 2;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const Camera& cam = scene.cameras.at(1);
  FeatureOptions fo;
  const ImageFeatures a = ExtractImageFeatures(fo, scene.images[0].pixels);
  const ImageFeatures b = ExtractImageFeatures(fo, scene.images[1].pixels);
  scene.images[0].cam_from_world = Perturbed(truth[0], Eigen::Vector3d(1.5, -1.0, 2.0), 4.0);
  scene.images[1].cam_from_world = Perturbed(truth[1], Eigen::Vector3d(-1.0, 1.5, -1.0), -3.0);
  for (auto& im : scene.images) im.pose_source = PoseSource::kDirect;
  GuidedMatchingOptions go;  // defaults: 2 m, 5 deg
  go.coarse_max_keypoints = 300;
  PairPrediction prediction;
  ASSERT_TRUE(PriorPrediction(go, scene, 0, 1, 0.0, &prediction));
  ASSERT_GT(prediction.band_px, go.coarse_band_px);
  GuidedMatchCounts counts;
  const TwoViewGeometry g = MatchGuided(go, MatchingOptions(), a, b, prediction, &counts);
  ASSERT_TRUE(g.verified());
  EXPECT_TRUE(counts.coarse);
  EXPECT_GT(counts.coarse_inliers, 20);
  EXPECT_GT(g.inliers.size(), 2u * counts.coarse_inliers);
  int good = 0;
  for (const auto& [i, j] : g.inliers)
    good += (TrueTransfer(cam, truth[0], truth[1], a.keypoints[i].cast<double>()) -
             b.keypoints[j].cast<double>())
                .norm() < 2.0;
  EXPECT_GT(good, 0.95 * g.inliers.size());
}

// In the pipeline (stage 3b): a weak image (blurred, noisy) whose unguided
// pairs all fail, with good direct poses (RTK + IMU). Guided by them its
// lost pairs verify, the layout places it and it is registered near its
// true pose; without stage 3b (and 6e) it stays out.
TEST(GuidedMatching, LostPairsOfAWeakImageAreRecoveredByTheDirectPoses) {
  testing::SyntheticSurvey s;
  s.tilt_deg = 0.5;
  std::vector<Rigid3d> truth;
  Scene base = testing::RenderSurvey(s, &truth);
  const int weak = 3;
  testing::DegradeImage(1.5, 40, 5, &base.images[weak].pixels);
  base.ground_up_m = 0.0;
  std::mt19937 rng(11);
  std::normal_distribution<double> pos(0, 0.15);
  for (size_t i = 0; i < base.images.size(); ++i) {
    auto& im = base.images[i];
    im.prior.sigma_m = Eigen::Vector3d::Constant(0.05);
    im.pose_source = PoseSource::kDirect;
    im.cam_from_world = Perturbed(truth[i], Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), 0.3);
  }
  for (bool guided : {true, false}) {
    Scene scene = base;
    SfmOptions o;
    o.guided = RtkImuOptions();
    o.guided_prior_matching = guided;
    o.leftovers.max_passes = 0;
    o.neighbour_pose_max_gap_s = 0;
    const SfmSummary summary = RunSfm(o, &scene);
    ASSERT_TRUE(summary.success) << summary.message;
    const Image& im = scene.images[weak];
    if (guided) {
      EXPECT_GE(summary.prior_guided.num_recovered, 1);
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()));
      EXPECT_EQ(im.pose_source, PoseSource::kSfm);
      EXPECT_LT((CenterInWorld(im.cam_from_world) - CenterInWorld(truth[weak])).norm(), 0.3);
      EXPECT_LT(RotationAngleDeg(im.cam_from_world.rotation, truth[weak].rotation), 0.5);
    } else {
      EXPECT_EQ(summary.num_registered, static_cast<int>(truth.size()) - 1);
      EXPECT_EQ(im.pose_source, PoseSource::kDirect);
    }
  }
}

TEST(GuidedMatching, PredictedOverlapFollowsTheBaseline) {
  testing::SyntheticSurvey s;
  s.strips = 1;
  s.per_strip = 2;
  s.tilt_deg = 0;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  const Camera& cam = scene.cameras.at(1);
  PairPrediction p;
  p.camera_a = p.camera_b = &cam;
  p.a_from_world = truth[0];
  p.b_from_world = truth[0];
  EXPECT_NEAR(PredictedOverlap(p), 1.0, 1e-9);
  // 8 m along a 46 m wide footprint (40 m height, 60 deg): ~83 % (9 x 9 grid).
  p.b_from_world = truth[1];
  EXPECT_NEAR(PredictedOverlap(p), 1 - 8.0 / (2 * 40 * std::tan(30 * M_PI / 180)), 0.12);
  // 60 m away: none.
  const Eigen::Vector3d far = CenterInWorld(truth[1]) + Eigen::Vector3d(60, 0, 0);
  p.b_from_world = Rigid3d(truth[1].rotation, -(truth[1].rotation * far));
  EXPECT_EQ(PredictedOverlap(p), 0.0);
}

TEST(GuidedMatching, OptionsAreChecked) {
  GuidedMatchingOptions o;
  std::string err;
  EXPECT_TRUE(o.Check(&err)) << err;
  o.prior_attitude_sigma_deg = 60;
  EXPECT_FALSE(o.Check(&err));
  EXPECT_NE(err.find("attitude"), std::string::npos) << err;
  o = GuidedMatchingOptions();
  o.min_overlap_fraction = 2;
  EXPECT_FALSE(o.Check(&err));
}

}  // namespace
}  // namespace evortho
