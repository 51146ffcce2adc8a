#include "sfm/tracks.h"

#include <algorithm>

#include <gtest/gtest.h>

#include "sfm/pair_selection.h"

namespace evortho {
namespace {

TwoViewGeometry Pair(int a, int b, std::vector<std::pair<int, int>> inliers) {
  TwoViewGeometry g;
  g.image_a = a;
  g.image_b = b;
  g.model = TwoViewModel::kFundamental;
  g.inliers = std::move(inliers);
  return g;
}

TEST(Tracks, UnionFindJoinsChainsAndDropsConflicts) {
  // Track A: 0:1 - 1:2 - 2:3 (length 3).
  // Track B: 0:5 - 1:6, 1:6 - 2:7, 2:7 - 0:8 -> hits image 0 twice: dropped.
  // Track C: 1:0 - 2:0.
  const std::vector<TwoViewGeometry> g = {
      Pair(0, 1, {{1, 2}, {5, 6}}), Pair(1, 2, {{2, 3}, {6, 7}, {0, 0}}), Pair(0, 2, {{8, 7}})};
  TrackSummary s;
  auto tracks = BuildTracks(TrackOptions(), {10, 10, 10}, g, &s);
  EXPECT_EQ(s.num_tracks, 2);
  EXPECT_EQ(s.num_dropped_conflicting, 1);
  std::sort(tracks.begin(), tracks.end(),
            [](const Track& x, const Track& y) { return x.size() > y.size(); });
  ASSERT_EQ(tracks[0].size(), 3u);
  EXPECT_EQ(tracks[0][0].image_idx, 0);
  EXPECT_EQ(tracks[0][0].keypoint_idx, 1);
  EXPECT_EQ(tracks[0][2].keypoint_idx, 3);
  EXPECT_EQ(tracks[1].size(), 2u);
  EXPECT_NEAR(s.mean_length, 2.5, 1e-12);
}

TEST(PairSelection, NearestNeighboursRadiusAndSequential) {
  Scene scene;
  // A row of 10 images 10 m apart, plus one far away, plus one without GNSS.
  for (int i = 0; i < 12; ++i) {
    Image im;
    im.image_id = i;
    im.name = "i" + std::to_string(10 + i);
    im.t_s = i;
    if (i < 11) {
      im.prior.valid = true;
      im.prior.position_in_world = Eigen::Vector3d(i < 10 ? 10.0 * i : 5000.0, 0, 100 + i);
    }
    scene.images.push_back(im);
  }
  PairSelectionOptions o;
  o.num_neighbors = 2;
  o.num_sequential = 0;
  PairSelectionSummary s;
  auto pairs = SelectPairs(o, scene, &s);
  auto has = [&](int a, int b) {
    return std::find(pairs.begin(), pairs.end(), std::make_pair(a, b)) != pairs.end();
  };
  EXPECT_TRUE(has(0, 1));
  EXPECT_TRUE(has(0, 2));
  EXPECT_FALSE(has(0, 3));
  EXPECT_FALSE(has(9, 10)) << "beyond the radius";
  for (int i = 0; i < 11; ++i) EXPECT_TRUE(has(i, 11)) << "no GNSS: paired with all";
  EXPECT_EQ(s.num_with_position, 11);
  o.num_sequential = 1;
  pairs = SelectPairs(o, scene);
  EXPECT_TRUE(has(9, 10)) << "sequential in time";
  // Without any position: exhaustive.
  for (auto& im : scene.images) im.prior.valid = false;
  pairs = SelectPairs(o, scene, &s);
  EXPECT_TRUE(s.exhaustive);
  EXPECT_EQ(pairs.size(), 12u * 11u / 2u);
}

}  // namespace
}  // namespace evortho
