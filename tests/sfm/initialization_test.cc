// InitializePoses (sfm/initialization.h) and its parts
// (sfm/layout_internal.h) on nadir surveys with exact matches.
#include "sfm/initialization.h"

#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "sfm/layout_internal.h"
#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// A flat nadir survey (2 strips of 6, 40 m up) with every pair that shares
// >= 20 points as a verified geometry of its (true) matches.
struct Survey {
  testing::StageFixture f;
  std::vector<TwoViewGeometry> geometries;
};

Survey MakeSurvey() {
  testing::SyntheticSurvey s;
  s.tilt_deg = 0;
  Survey out;
  out.f = testing::MakeStageFixture(s, 600, 0, 61);
  // Keypoints with 0.3 px noise. (Exact matches make the robust sigma of
  // the layout collapse to its 1e-9 floor, and the GNSS anchors then weigh
  // nothing against them: the block shifts by metres.)
  std::mt19937 rng(4);
  std::normal_distribution<float> noise(0, 0.3f);
  for (auto& f : out.f.features)
    for (auto& kp : f.keypoints) kp += Eigen::Vector2f(noise(rng), noise(rng));
  const int n = static_cast<int>(out.f.scene.images.size());
  for (int a = 0; a < n; ++a)
    for (int b = a + 1; b < n; ++b) {
      TwoViewGeometry g;
      g.image_a = a;
      g.image_b = b;
      g.model = TwoViewModel::kHomography;
      for (const Track& t : out.f.tracks) {
        int ka = -1, kb = -1;
        for (const TrackObservation& o : t) {
          if (o.image_idx == a) ka = o.keypoint_idx;
          if (o.image_idx == b) kb = o.keypoint_idx;
        }
        if (ka >= 0 && kb >= 0) g.inliers.push_back({ka, kb});
      }
      if (g.inliers.size() >= 20) out.geometries.push_back(g);
    }
  return out;
}

double MaxCentreError(const Survey& s, const std::vector<char>& initialized) {
  double e = 0;
  for (size_t i = 0; i < s.f.truth.size(); ++i)
    if (initialized[i])
      e = std::max(
          e,
          (CenterInWorld(s.f.scene.images[i].cam_from_world) - CenterInWorld(s.f.truth[i])).norm());
  return e;
}

TEST(InitializePoses, PairGraphComponentsLargestFirst) {
  std::vector<TwoViewGeometry> g(3);
  g[0].image_a = 0, g[0].image_b = 1;
  g[1].image_a = 3, g[1].image_b = 4;
  g[2].image_a = 4, g[2].image_b = 2;
  std::vector<std::vector<int>> adj;
  const auto c = PairGraphComponents(6, g, &adj);
  ASSERT_EQ(c.size(), 2u);  // image 5 has no pair: in none
  EXPECT_EQ(c[0], (std::vector<int>{2, 3, 4}));
  EXPECT_EQ(c[1], (std::vector<int>{0, 1}));
  EXPECT_EQ(adj[4].size(), 2u);
}

TEST(InitializePoses, TheLayoutMapsOntoGnssByASimilarity) {
  // Three images whose layout centres are the GNSS positions under
  // g = s z + tau; the robust similarity finds s and maps them exactly.
  LayoutProblem p;
  p.m = 3;
  const std::complex<double> s_true = 2.0 * std::polar(1.0, 0.3), tau(5, -7);
  Eigen::VectorXd x(12);
  x << 1, 0, 0, 0, 1, 0.1, 3, 1, 0.9, 0, -2, 4;
  for (int k = 0; k < 3; ++k) {
    const std::complex<double> g = s_true * std::complex<double>(x(4 * k + 2), x(4 * k + 3)) + tau;
    p.idx.push_back(k);
    p.gnss.push_back(Eigen::Vector3d(g.real(), g.imag(), 40));
  }
  const std::complex<double> s = MapLayoutToGnss(InitializationOptions(), p, &x);
  EXPECT_LT(std::abs(s - s_true), 1e-9);
  for (int k = 0; k < 3; ++k)
    EXPECT_LT((x.segment<2>(4 * k + 2) - p.gnss[k].head<2>()).norm(), 1e-9);
  // The similarity scales and turns each image's (a, b): heights double.
  EXPECT_NEAR(x.segment<2>(0).norm(), 2.0, 1e-9);
}

TEST(InitializePoses, WithGnssTheLayoutPlacesEveryImage) {
  Survey s = MakeSurvey();
  std::vector<char> initialized;
  const InitializationSummary sum = InitializePoses(InitializationOptions(), s.f.features,
                                                    s.geometries, &s.f.scene, &initialized);
  EXPECT_EQ(sum.num_initialized, 12);
  EXPECT_TRUE(sum.used_gnss);
  EXPECT_EQ(sum.num_components, 1);
  EXPECT_NEAR(sum.ground_up_m, 0, 0.2);
  EXPECT_NEAR(sum.median_height_m, 40, 0.4);
  EXPECT_LT(MaxCentreError(s, initialized), 0.5);
  for (size_t i = 0; i < s.f.truth.size(); ++i) {
    EXPECT_LT(RotationAngleDeg(s.f.scene.images[i].cam_from_world.rotation, s.f.truth[i].rotation),
              1.0)
        << i;
  }
}

TEST(InitializePoses, AFalsePairDoesNotBendTheAnchoredLayout) {
  Survey s = MakeSurvey();
  // Images 0 and 6 (opposite ends of the strips) "match" on 60 random
  // keypoint pairs.
  TwoViewGeometry bad;
  bad.image_a = 0;
  bad.image_b = 6;
  bad.model = TwoViewModel::kHomography;
  std::mt19937 rng(9);
  std::uniform_int_distribution<int> ka(0, static_cast<int>(s.f.features[0].size()) - 1),
      kb(0, static_cast<int>(s.f.features[6].size()) - 1);
  for (int k = 0; k < 60; ++k) bad.inliers.push_back({ka(rng), kb(rng)});
  s.geometries.push_back(bad);
  std::vector<char> initialized;
  InitializePoses(InitializationOptions(), s.f.features, s.geometries, &s.f.scene, &initialized);
  EXPECT_LT(MaxCentreError(s, initialized), 0.5);
}

TEST(InitializePoses, WithoutGnssTheLayoutIsInUnitsOfTheReferenceHeight) {
  Survey s = MakeSurvey();
  for (auto& im : s.f.scene.images) im.prior.valid = false;
  std::vector<char> initialized;
  const InitializationSummary sum = InitializePoses(InitializationOptions(), s.f.features,
                                                    s.geometries, &s.f.scene, &initialized);
  EXPECT_FALSE(sum.used_gnss);
  EXPECT_EQ(sum.num_initialized, 12);
  EXPECT_NEAR(sum.median_height_m, 1.0, 0.02);  // the reference image's height is 1
  // Neighbours 8 m apart at 40 m: 0.2 heights.
  const double d = (CenterInWorld(s.f.scene.images[0].cam_from_world) -
                    CenterInWorld(s.f.scene.images[1].cam_from_world))
                       .head<2>()
                       .norm();
  EXPECT_NEAR(d / sum.median_height_m, 0.2, 0.004);
}

}  // namespace
}  // namespace evortho
