#include "sfm/strip_priors.h"

#include <cmath>

#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TEST(StripPriors, AcrossLineSpreadIsTheRmsDistanceFromTheLine) {
  std::vector<Eigen::Vector3d> xs;
  for (int i = 0; i < 10; ++i) xs.push_back(Eigen::Vector3d(3.0 * i, 0, 40));
  EXPECT_NEAR(AcrossLineSpread(xs), 0, 1e-9);
  // Pairs 1 m either side of the line y = 0.
  for (int i = 0; i < 10; ++i) xs.push_back(Eigen::Vector3d(3.0 * i, 1, 40));
  for (int i = 0; i < 10; ++i) xs[i].y() = -1;
  EXPECT_NEAR(AcrossLineSpread(xs), 1.0, 1e-9);
  EXPECT_EQ(AcrossLineSpread({Eigen::Vector3d::Zero()}), 0);
}

TEST(StripPriors, ResolvableSpreadFollowsTheGnssSigma) {
  testing::StageFixture f = testing::MakeStageFixture({}, 10, 0, 1);
  BundleAdjustmentOptions ba;  // 3 m without a claimed accuracy
  EXPECT_NEAR(ResolvableSpreadM(ba, f.scene), 3.0 / std::tan(M_PI / 180), 1e-9);
  for (auto& im : f.scene.images) im.prior.sigma_m = Eigen::Vector3d(0.02, 0.02, 0.04);
  EXPECT_NEAR(ResolvableSpreadM(ba, f.scene), 0.02 / std::tan(M_PI / 180), 1e-9);
}

TEST(StripPriors, OnlySecondaryStripsOnALineGetAxisPriors) {
  // Two strips 14 m apart; each strip's centres on a line.
  testing::StageFixture f = testing::MakeStageFixture({}, 10, 0, 1);
  const double spread = 0.5;  // GNSS fixes a roll from 0.5 m across
  std::vector<int> first, second;
  for (int i = 0; i < 6; ++i) first.push_back(i);
  for (int i = 6; i < 12; ++i) second.push_back(i);
  EXPECT_TRUE(IsFreeStrip(f.scene, second, spread));
  std::vector<int> both = first;
  both.insert(both.end(), second.begin(), second.end());
  EXPECT_FALSE(IsFreeStrip(f.scene, both, spread));  // 7 m across
  EXPECT_FALSE(IsFreeStrip(f.scene, {6}, spread));   // one image is no line
  BundleAdjustmentOptions ba;
  EXPECT_EQ(AddStripAxisPriors({first, second}, f.scene, spread, &ba), 1);
  ASSERT_EQ(ba.optical_axis_priors.size(), 6u);
  for (int i : second) {
    ASSERT_TRUE(ba.optical_axis_priors.count(i));
    EXPECT_LT(
        (ba.optical_axis_priors[i] - OpticalAxisInWorld(f.scene.images[i].cam_from_world)).norm(),
        1e-12);
  }
  BundleAdjustmentOptions none;
  EXPECT_EQ(AddStripAxisPriors({both}, f.scene, spread, &none), 0);  // the largest is left alone
  EXPECT_TRUE(none.optical_axis_priors.empty());
}

}  // namespace
}  // namespace evortho
