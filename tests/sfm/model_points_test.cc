#include "sfm/model_points.h"

#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TrackModel TrueModel(const testing::StageFixture& f) {
  TrackModel m;
  m.tracks = f.tracks;
  for (size_t t = 0; t < f.tracks.size(); ++t)
    m.states.push_back({true, f.points[t], std::vector<char>(f.tracks[t].size(), 1)});
  return m;
}

TEST(CollectModelPoints, PointsOfRegisteredImagesWithTheirErrors) {
  testing::StageFixture f = testing::MakeStageFixture({}, 100, 4, 31);
  TrackModel m = TrueModel(f);
  // Track 0: one keypoint 3 px off; track 1 invalid.
  const TrackObservation ob = f.tracks[0][0];
  f.features[ob.image_idx].keypoints[ob.keypoint_idx] += Eigen::Vector2f(3, 0);
  m.states[1].valid = false;
  const std::vector<char> registered(f.scene.images.size(), 1);
  const ModelPoints mp = CollectModelPoints(m, f.features, f.scene, registered);
  ASSERT_EQ(mp.points.size(), f.points.size() - 1);
  EXPECT_EQ(mp.heights_up_m.size(), mp.points.size());
  const int64_t expected_obs = static_cast<int64_t>(f.observations.size() - f.tracks[1].size());
  EXPECT_EQ(mp.num_observations, expected_obs);
  EXPECT_NEAR(mp.rmse_px, std::sqrt(9.0 / expected_obs), 1e-4);
  EXPECT_NEAR(mp.points[0].error_px, 3.0 / f.tracks[0].size(), 1e-4);
  EXPECT_NEAR(mp.mean_track_length, double(expected_obs) / mp.points.size(), 1e-12);
  // Tracks reference image ids; the colour is that of the first keypoint.
  EXPECT_EQ(mp.points[0].track[0].image_id, f.scene.images[ob.image_idx].image_id);
  EXPECT_EQ(mp.points[0].track[0].point2D_idx, ob.keypoint_idx);
  EXPECT_EQ(mp.points[0].color, f.features[ob.image_idx].colors[ob.keypoint_idx]);
  EXPECT_NEAR(mp.heights_up_m[0], f.points[0].z(), 1e-12);
}

TEST(CollectModelPoints, ATrackNeedsTwoRegisteredObservations) {
  testing::StageFixture f = testing::MakeStageFixture({}, 100, 4, 32);
  const TrackModel m = TrueModel(f);
  std::vector<char> registered(f.scene.images.size(), 0);
  registered[0] = 1;
  EXPECT_TRUE(CollectModelPoints(m, f.features, f.scene, registered).points.empty());
  registered[1] = 1;
  const ModelPoints mp = CollectModelPoints(m, f.features, f.scene, registered);
  ASSERT_FALSE(mp.points.empty());
  for (const Point3D& p : mp.points) {
    EXPECT_EQ(p.track.size(), 2u);
    EXPECT_NEAR(p.error_px, 0, 1e-3);
  }
  EXPECT_NEAR(mp.mean_track_length, 2.0, 1e-12);
}

}  // namespace
}  // namespace evortho
