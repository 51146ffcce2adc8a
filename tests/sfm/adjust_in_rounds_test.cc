#include "sfm/adjust_in_rounds.h"

#include <random>
#include <set>

#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

// RTK fixes at the true centres, poses perturbed (0.3 m, 0.3 deg), keypoints with 0.3 px noise, and
// one keypoint of every 10th track moved 40 px (a false match).
struct Rounds {
  testing::StageFixture f;
  TrackModel model;
  std::map<int, Camera> priors;
  std::vector<char> active;
  std::vector<std::pair<int, int>> outliers;  // (image, keypoint)
};

Rounds MakeRounds() {
  Rounds r;
  r.f = testing::MakeStageFixture({}, 400, 5, 21);
  for (auto& im : r.f.scene.images) im.prior.sigma_m = Eigen::Vector3d(0.02, 0.02, 0.04);  // RTK
  std::mt19937 rng(3);
  std::normal_distribution<double> n(0, 1);
  for (auto& im : r.f.scene.images) {
    const Eigen::Vector3d c =
        CenterInWorld(im.cam_from_world) + 0.3 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const Eigen::Vector3d aa = 0.3 * M_PI / 180 * Eigen::Vector3d(n(rng), n(rng), n(rng));
    const Eigen::Quaterniond q =
        (Eigen::Quaterniond(Eigen::AngleAxisd(aa.norm(), aa.normalized())) *
         im.cam_from_world.rotation)
            .normalized();
    im.cam_from_world = Rigid3d(q, -(q * c));
  }
  for (auto& f : r.f.features)
    for (auto& kp : f.keypoints) kp += 0.3f * Eigen::Vector2f(n(rng), n(rng));
  // False matches where the other views outvote them (tracks of >= 4).
  for (size_t t = 0; t < r.f.tracks.size(); t += 10) {
    if (r.f.tracks[t].size() < 4) continue;
    const TrackObservation& ob = r.f.tracks[t][0];
    r.f.features[ob.image_idx].keypoints[ob.keypoint_idx] += Eigen::Vector2f(40, 40);
    r.outliers.push_back({ob.image_idx, ob.keypoint_idx});
  }
  r.model.tracks = r.f.tracks;
  r.model.states.assign(r.f.tracks.size(), TrackState());
  r.priors = r.f.scene.cameras;
  r.active.assign(r.f.scene.images.size(), 1);
  return r;
}

double MaxCentreError(const Rounds& r) {
  double e = 0;
  for (size_t i = 0; i < r.f.truth.size(); ++i)
    e = std::max(
        e,
        (CenterInWorld(r.f.scene.images[i].cam_from_world) - CenterInWorld(r.f.truth[i])).norm());
  return e;
}

TEST(AdjustInRounds, RoundsRecoverThePosesAndDropTheFalseMatches) {
  Rounds r = MakeRounds();
  SfmOptions o;
  o.bundle.refine_focal = o.bundle.refine_principal_point = o.bundle.refine_distortion = false;
  o.bundle.gnss_bias_knot_s = 0;
  BundleAdjustmentOptions ba = o.bundle;
  std::vector<BundleAdjustmentSummary> rounds;
  const RoundInputs in{&r.f.features, &r.priors, &r.active};
  EXPECT_GT(MaxCentreError(r), 0.4);
  const RoundsResult result = AdjustInRounds(o, 0, in, &r.f.scene, &r.model, &ba, &rounds);
  ASSERT_EQ(result.outcome, RoundsOutcome::kAdjusted) << result.message;
  ASSERT_EQ(rounds.size(), 3u);
  EXPECT_LT(rounds.back().final_rmse_px, 0.6);
  EXPECT_LT(MaxCentreError(r), 0.05);
  // Every false match is out of the final model (2 px threshold).
  std::set<std::pair<int, int>> kept;
  for (size_t t = 0; t < r.model.tracks.size(); ++t)
    for (size_t k = 0; k < r.model.tracks[t].size(); ++k)
      if (r.model.states[t].valid && r.model.states[t].kept[k])
        kept.insert({r.model.tracks[t][k].image_idx, r.model.tracks[t][k].keypoint_idx});
  ASSERT_GT(r.outliers.size(), 10u);
  for (const auto& o_bad : r.outliers) EXPECT_FALSE(kept.count(o_bad));
  // The last round's options are carried out (weights re-estimated).
  EXPECT_LT(ba.reprojection_sigma_px, 1.0);
  EXPECT_EQ(ba.max_iterations, o.bundle.max_iterations);
}

TEST(AdjustInRounds, ResumedFromALaterRoundRunsOnlyTheRest) {
  Rounds r = MakeRounds();
  SfmOptions o;
  BundleAdjustmentOptions ba = o.bundle;
  std::vector<BundleAdjustmentSummary> rounds;
  const RoundInputs in{&r.f.features, &r.priors, &r.active};
  ASSERT_EQ(AdjustInRounds(o, 2, in, &r.f.scene, &r.model, &ba, &rounds).outcome,
            RoundsOutcome::kAdjusted);
  EXPECT_EQ(rounds.size(), 1u);
}

TEST(AdjustInRounds, ARoundWithoutObservationsFails) {
  Rounds r = MakeRounds();
  r.active.assign(r.active.size(), 0);
  SfmOptions o;
  BundleAdjustmentOptions ba = o.bundle;
  std::vector<BundleAdjustmentSummary> rounds;
  const RoundInputs in{&r.f.features, &r.priors, &r.active};
  const RoundsResult result = AdjustInRounds(o, 0, in, &r.f.scene, &r.model, &ba, &rounds);
  EXPECT_EQ(result.outcome, RoundsOutcome::kBundleFailed);
  EXPECT_EQ(result.message, "no observations to adjust");
  EXPECT_TRUE(rounds.empty());
}

}  // namespace
}  // namespace evortho
