#include "sfm/matching.h"

#include <algorithm>
#include <numeric>
#include <random>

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

// FLANN's trees and LSH tables draw from the calling thread's cv::theRNG(),
// whose state depends on what that thread did before: the matches of a pair
// changed with the thread count and between runs until the index was seeded
// from the descriptors. RANSAC/USAC seed themselves (guarded here too).
TEST(Matching, SameMatchesWhateverTheThreadsRandomState) {
  testing::SyntheticSurvey s;
  s.per_strip = 2;
  s.strips = 1;
  std::vector<Rigid3d> truth;
  const Scene scene = testing::RenderSurvey(s, &truth);
  for (FeatureType type : {FeatureType::kSift, FeatureType::kOrb}) {
    FeatureOptions fo;
    fo.type = type;
    const ImageFeatures a = ExtractImageFeatures(fo, scene.images[0].pixels);
    const ImageFeatures b = ExtractImageFeatures(fo, scene.images[1].pixels);
    MatchingOptions mo;
    std::vector<std::pair<int, int>> first_putative;
    TwoViewGeometry first;
    for (uint64_t state : {1ull, 0x9e3779b97f4a7c15ull, 12345ull}) {
      cv::theRNG().state = state;
      const auto putative = MatchDescriptors(mo, a, b);
      const TwoViewGeometry g = VerifyMatches(mo, a, b, putative);
      if (state == 1) {
        first_putative = putative;
        first = g;
        ASSERT_TRUE(g.verified());
        continue;
      }
      EXPECT_EQ(putative, first_putative) << FeatureTypeName(type) << " state " << state;
      EXPECT_EQ(g.inliers, first.inliers) << FeatureTypeName(type) << " state " << state;
    }
  }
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

// Descriptors of b are those of a, permuted and slightly perturbed: exact
// search (brute force) finds every correspondence; FLANN with few checks
// loses some, and the checks scaled with the descriptor count win them back.
TEST(Matching, BruteForceIsExactAndScaledChecksRecoverFlannLosses) {
  const int n = 3000;
  std::mt19937 rng(7);
  std::normal_distribution<float> g(0, 1), noise(0, 0.02f);
  ImageFeatures a, b;
  a.descriptors.create(n, 128, CV_32F);
  b.descriptors.create(n, 128, CV_32F);
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), rng);
  for (int i = 0; i < n; ++i) {
    cv::Mat row = a.descriptors.row(i);
    for (int c = 0; c < 128; ++c) row.at<float>(c) = std::abs(g(rng));
    cv::normalize(row, row);
    for (int c = 0; c < 128; ++c)
      b.descriptors.at<float>(perm[i], c) = row.at<float>(c) + noise(rng);
  }
  a.keypoints.assign(n, Eigen::Vector2f::Zero());
  b.keypoints.assign(n, Eigen::Vector2f::Zero());
  auto correct = [&](const std::vector<std::pair<int, int>>& m) {
    int k = 0;
    for (const auto& [i, j] : m) k += perm[i] == j;
    return k;
  };
  MatchingOptions exact;
  exact.brute_force = true;
  MatchStageCounts c;
  const auto m_exact = MatchDescriptors(exact, a, b, &c);
  EXPECT_EQ(c.num_a, n);
  EXPECT_EQ(c.num_b, n);
  EXPECT_GE(c.ratio_ab, c.mutual);
  EXPECT_EQ(c.mutual, static_cast<int>(m_exact.size()));
  EXPECT_GT(correct(m_exact), 0.99 * n);

  MatchingOptions fixed;  // a fixed 4 checks
  fixed.min_checks = 4;
  fixed.checks_per_1000_descriptors = 0;
  MatchingOptions scaled = fixed;  // 4 floor, 60 checks at 3000
  scaled.checks_per_1000_descriptors = 20;
  const int n_fixed = correct(MatchDescriptors(fixed, a, b));
  const int n_scaled = correct(MatchDescriptors(scaled, a, b));
  EXPECT_LT(n_fixed, 0.95 * correct(m_exact));
  EXPECT_GT(n_scaled, n_fixed);
  std::printf("correct matches: exact %d, FLANN 4 checks %d, scaled (60) %d of %d\n",
              correct(m_exact), n_fixed, n_scaled, n);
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
  for (auto& im : scene.images)
    im.prior.position_in_world += Eigen::Vector3d(n(rng), n(rng), n(rng));
  std::vector<char> init;
  const auto summary = InitializePoses(InitializationOptions(), features, geoms, &scene, &init);
  EXPECT_EQ(summary.num_initialized, static_cast<int>(scene.images.size()));
  EXPECT_NEAR(summary.median_height_m, s.height_m, 0.1 * s.height_m);
  EXPECT_NEAR(summary.ground_up_m, 0.0, 2.0);
  for (size_t i = 0; i < truth.size(); ++i) {
    ASSERT_TRUE(init[i]);
    const Eigen::Vector3d c = CenterInWorld(scene.images[i].cam_from_world);
    EXPECT_LT((c - CenterInWorld(truth[i])).head<2>().norm(), 3.0) << i;
    EXPECT_LT(RotationAngleDeg(scene.images[i].cam_from_world.rotation, truth[i].rotation), 5.0)
        << i;
  }
}

// Coherent false pairs (repeated structure, noise patterns at night): 20
// random pairs of 80 matches each, related by a similarity turned 120 deg
// and shifted. The layout from images alone bends towards them (median
// height 23 m for 40, 14 m RMS from GNSS); anchored to GNSS they are
// rejected whole and the poses stay right.
TEST(Initialization, LayoutAnchoredToGnssRejectsCoherentFalsePairs) {
  testing::SyntheticSurvey s;
  s.strips = 3;
  std::vector<Rigid3d> truth;
  Scene scene = testing::RenderSurvey(s, &truth);
  std::vector<ImageFeatures> features;
  ExtractFeatures(FeatureOptions(), scene, "", &features);
  auto geoms = MatchPairs(MatchingOptions(), features, SelectPairs(PairSelectionOptions(), scene));
  const int true_pairs = static_cast<int>(geoms.size());
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> ux(0, s.width - 1), uy(0, s.height - 1);
  const Eigen::Rotation2Df turn(2.1f);
  std::uniform_int_distribution<int> pick(0, s.strips * s.per_strip - 1);
  for (int f = 0; f < 20; ++f) {
    const int a = pick(rng), b = pick(rng);
    if (a == b) continue;
    TwoViewGeometry g;
    g.image_a = a;
    g.image_b = b;
    g.model = TwoViewModel::kHomography;
    for (int k = 0; k < 80; ++k) {
      const Eigen::Vector2f p(ux(rng), uy(rng));
      const Eigen::Vector2f c(0.5f * s.width, 0.5f * s.height);
      const Eigen::Vector2f q = turn * (p - c) * 0.8f + c + Eigen::Vector2f(60, -40);
      features[a].keypoints.push_back(p);
      features[b].keypoints.push_back(q);
      g.inliers.emplace_back(static_cast<int>(features[a].keypoints.size()) - 1,
                             static_cast<int>(features[b].keypoints.size()) - 1);
    }
    geoms.push_back(g);
  }
  ASSERT_GT(true_pairs, 30);
  for (auto& im : scene.images) im.prior.sigma_m = Eigen::Vector3d::Constant(0.02);
  auto worst = [&](bool anchored, double* max_centre_m, double* max_rot_deg, double* height_m) {
    Scene sc = scene;
    InitializationOptions o;
    o.anchor_to_gnss = anchored;
    std::vector<char> init;
    const auto summary = InitializePoses(o, features, geoms, &sc, &init);
    EXPECT_EQ(summary.num_initialized, static_cast<int>(sc.images.size())) << anchored;
    *max_centre_m = *max_rot_deg = 0;
    for (size_t i = 0; i < truth.size(); ++i) {
      if (!init[i]) continue;
      const Eigen::Vector3d c = CenterInWorld(sc.images[i].cam_from_world);
      *max_centre_m = std::max(*max_centre_m, (c - CenterInWorld(truth[i])).head<2>().norm());
      *max_rot_deg = std::max(
          *max_rot_deg, RotationAngleDeg(sc.images[i].cam_from_world.rotation, truth[i].rotation));
    }
    *height_m = summary.median_height_m;
  };
  double free_centre, free_rot, free_h, anchored_centre, anchored_rot, anchored_h;
  worst(false, &free_centre, &free_rot, &free_h);
  worst(true, &anchored_centre, &anchored_rot, &anchored_h);
  EXPECT_LT(anchored_centre, 3.0);
  EXPECT_LT(anchored_rot, 5.0);
  EXPECT_NEAR(anchored_h, s.height_m, 0.1 * s.height_m);
  // The false pairs do bend the free layout.
  EXPECT_GT(std::max(free_rot / 5.0, free_centre / 3.0), 1.0)
      << "free layout: centres " << free_centre << " m, rotations " << free_rot << " deg";
}

TEST(Initialization, NadirRotationLooksDownWithImageTopAtHeading) {
  const Eigen::Matrix3d r = NadirWorldFromCam(90);  // image top towards east
  EXPECT_NEAR(r.col(2).z(), -1.0, 1e-12);
  EXPECT_NEAR((-r.col(1)).x(), 1.0, 1e-12);
}

}  // namespace
}  // namespace evortho
