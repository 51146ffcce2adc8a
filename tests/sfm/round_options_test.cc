#include "sfm/round_options.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TEST(RoundOptions, EarlyRoundsHoldIntrinsicsAndCapTheSolve) {
  SfmOptions o;  // thresholds 24, 6, 2 px; intrinsics from round 1
  BundleAdjustmentOptions carried = o.bundle;
  carried.reprojection_sigma_px = 0.3;  // carried weights stay
  carried.gnss_min_sigma_m = Eigen::Vector3d(1, 1, 2);
  const BundleAdjustmentOptions r0 = RoundOptions(o, carried, 0, {});
  EXPECT_FALSE(r0.refine_focal);
  EXPECT_FALSE(r0.refine_principal_point);
  EXPECT_FALSE(r0.refine_distortion);
  EXPECT_DOUBLE_EQ(r0.loss_scale_px, 24.0 / 8);
  EXPECT_EQ(r0.max_iterations, 30);
  EXPECT_DOUBLE_EQ(r0.function_tolerance, 1e-4);
  EXPECT_DOUBLE_EQ(r0.reprojection_sigma_px, 0.3);
  EXPECT_EQ(r0.gnss_min_sigma_m, Eigen::Vector3d(1, 1, 2));
  const BundleAdjustmentOptions r1 = RoundOptions(o, r0, 1, {});
  EXPECT_TRUE(r1.refine_focal && r1.refine_principal_point && r1.refine_distortion);
  EXPECT_DOUBLE_EQ(r1.loss_scale_px, 1.0);  // 6 / 8 is below the 1 px floor
  EXPECT_EQ(r1.max_iterations, 30);
  const BundleAdjustmentOptions r2 = RoundOptions(o, r1, 2, {});
  EXPECT_EQ(r2.max_iterations, o.bundle.max_iterations);
  EXPECT_DOUBLE_EQ(r2.function_tolerance, o.bundle.function_tolerance);
  EXPECT_DOUBLE_EQ(r2.loss_scale_px, 1.0);
}

TEST(RoundOptions, CalibratedCamerasAreHeldUnlessAsked) {
  SfmOptions o;
  EXPECT_EQ(RoundOptions(o, o.bundle, 1, {3}).calibrated_camera_ids, std::set<int>{3});
  o.refine_calibrated_intrinsics = true;
  EXPECT_TRUE(RoundOptions(o, o.bundle, 1, {3}).calibrated_camera_ids.empty());
  // A flag off in the options stays off in every round.
  o.bundle.refine_distortion = false;
  EXPECT_FALSE(RoundOptions(o, o.bundle, 2, {}).refine_distortion);
}

TEST(RoundOptions, WeightsFollowTheRound) {
  testing::StageFixture f = testing::MakeStageFixture({}, 10, 0, 1);
  // Centres 2 m east and 1 m up of their fixes.
  for (auto& im : f.scene.images) im.prior.position_in_world -= Eigen::Vector3d(2, 0, 1);
  const std::vector<char> active(f.scene.images.size(), 1);
  Eigen::Vector3d rms;
  EXPECT_EQ(GnssMisfitRms(f.scene, active, &rms), 12);
  EXPECT_LT((rms - Eigen::Vector3d(2, 0, 1)).norm(), 1e-9);
  SfmOptions o;
  BundleAdjustmentOptions ba = o.bundle;
  BundleAdjustmentSummary round;
  round.final_sigma_px = 0.01;  // below the floor
  UpdateRoundWeights(o, 0, round, f.scene, active, &ba);
  EXPECT_DOUBLE_EQ(ba.reprojection_sigma_px, o.min_reprojection_sigma_px);
  EXPECT_NEAR(ba.gnss_min_sigma_m.x(), std::sqrt(2.0), 1e-9);  // sqrt((4 + 0) / 2)
  EXPECT_NEAR(ba.gnss_min_sigma_m.y(), std::sqrt(2.0), 1e-9);
  EXPECT_NEAR(ba.gnss_min_sigma_m.z(), 1.0, 1e-9);
  round.final_sigma_px = 7;  // a diverged round: capped
  UpdateRoundWeights(o, 1, round, f.scene, active, &ba);
  EXPECT_DOUBLE_EQ(ba.reprojection_sigma_px, o.max_reprojection_sigma_px);
  // Fewer than 3 images with GNSS: the floors stay.
  std::vector<char> two(active.size(), 0);
  two[0] = two[1] = 1;
  BundleAdjustmentOptions held = o.bundle;
  UpdateRoundWeights(o, 0, round, f.scene, two, &held);
  EXPECT_EQ(held.gnss_min_sigma_m, o.bundle.gnss_min_sigma_m);
}

TEST(RoundOptions, TrackNoiseWeighsPositionsWithoutAccuracy) {
  // Fixes with 0.3 m white noise and no claimed accuracy: the priors get
  // the noise read off the track (over the white fraction), not 3 m.
  testing::SyntheticSurvey s;
  s.per_strip = 12;
  testing::StageFixture f = testing::MakeStageFixture(s, 10, 0, 1);
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, 0.3);
  for (auto& im : f.scene.images)
    im.prior.position_in_world += Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
  SfmOptions o;
  BundleAdjustmentOptions ba = o.bundle;
  const GnssNoiseEstimate ge = WeighGnssFromTrack(o, f.scene, &ba);
  ASSERT_TRUE(ge.valid);
  EXPECT_GT(ge.sigma_h_m, 0.15);
  EXPECT_LT(ge.sigma_h_m, 0.6);
  EXPECT_NEAR(ba.gnss_sigma_m, ge.sigma_h_m / GnssWhiteFraction(ba), 1e-12);
  EXPECT_NEAR(ba.gnss_sigma_v_m, ge.sigma_v_m / GnssWhiteFraction(ba), 1e-12);
  // Most images claim an accuracy: the claims stand.
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d(0.3, 0.3, 0.5);
  BundleAdjustmentOptions claimed = o.bundle;
  EXPECT_FALSE(WeighGnssFromTrack(o, f.scene, &claimed).valid);
  EXPECT_DOUBLE_EQ(claimed.gnss_sigma_m, 3.0);
  o.estimate_gnss_noise_from_track = false;
  BundleAdjustmentOptions off = o.bundle;
  EXPECT_FALSE(WeighGnssFromTrack(o, f.scene, &off).valid);
  EXPECT_DOUBLE_EQ(off.gnss_sigma_m, 3.0);
}

}  // namespace
}  // namespace evortho
