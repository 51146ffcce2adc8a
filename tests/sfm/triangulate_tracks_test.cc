#include "sfm/triangulate_tracks.h"

#include <gtest/gtest.h>

#include "tests/sfm/synthetic.h"

namespace evortho {
namespace {

TEST(TriangulateTracks, TracksOfTruePosesGiveTheTruePoints) {
  testing::StageFixture f = testing::MakeStageFixture({}, 200, 5, 11);
  TrackModel model;
  model.tracks = f.tracks;
  model.states.assign(f.tracks.size(), TrackState());
  const std::vector<char> active(f.scene.images.size(), 1);
  TriangulateTracks(TriangulationOptions(), 2.0, f.features, active, &f.scene, &model);
  ASSERT_EQ(f.scene.points.size(), f.points.size());
  EXPECT_EQ(model.observations.size(), f.observations.size());
  ASSERT_EQ(model.point_track.size(), f.points.size());
  for (size_t p = 0; p < f.scene.points.size(); ++p) {
    const int t = model.point_track[p];
    EXPECT_TRUE(model.states[t].valid);
    EXPECT_LT((f.scene.points[p].xyz - f.points[t]).norm(), 1e-4) << p;
  }
  for (const BaObservation& o : model.observations) EXPECT_LT(ObservationErrorPx(f.scene, o), 1e-3);
}

TEST(TriangulateTracks, AnObservationBeyondTheThresholdIsNotKept) {
  testing::StageFixture f = testing::MakeStageFixture({}, 50, 5, 12);
  // A track with at least three views; its first keypoint moved 30 px.
  size_t t = 0;
  while (f.tracks[t].size() < 3) ++t;
  const TrackObservation bad = f.tracks[t][0];
  f.features[bad.image_idx].keypoints[bad.keypoint_idx] += Eigen::Vector2f(30, 0);
  TrackModel model;
  model.tracks = f.tracks;
  model.states.assign(f.tracks.size(), TrackState());
  const std::vector<char> active(f.scene.images.size(), 1);
  TriangulateTracks(TriangulationOptions(), 4.0, f.features, active, &f.scene, &model);
  ASSERT_TRUE(model.states[t].valid);
  EXPECT_EQ(model.states[t].kept[0], 0);
  for (size_t k = 1; k < f.tracks[t].size(); ++k) EXPECT_EQ(model.states[t].kept[k], 1);
  EXPECT_LT((model.states[t].xyz - f.points[t]).norm(), 1e-4);
  EXPECT_EQ(model.observations.size(), f.observations.size() - 1);
}

TEST(TriangulateTracks, ATrackSeenByOneActiveImageIsInvalid) {
  testing::StageFixture f = testing::MakeStageFixture({}, 20, 5, 13);
  std::vector<char> active(f.scene.images.size(), 0);
  active[f.tracks[0][0].image_idx] = 1;
  TrackState state;
  state.valid = true;
  RefreshTrack(TriangulationOptions(), 2.0, f.tracks[0], f.scene, active, f.features, &state);
  EXPECT_FALSE(state.valid);
  EXPECT_EQ(state.kept, std::vector<char>(f.tracks[0].size(), 0));
}

}  // namespace
}  // namespace evortho
