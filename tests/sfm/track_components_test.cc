#include "sfm/track_components.h"

#include <set>

#include <gtest/gtest.h>

namespace evortho {
namespace {

// Tracks 0-1, 1-2 (one block), 3-4 (another), and 2-3 through a track that
// is not triangulated.
TrackModel Model() {
  TrackModel m;
  m.tracks = {{{0, 0}, {1, 0}}, {{1, 1}, {2, 0}}, {{3, 0}, {4, 0}}, {{2, 1}, {3, 1}}};
  m.states.resize(4);
  for (int t = 0; t < 3; ++t) m.states[t] = {true, Eigen::Vector3d::Zero(), {1, 1}};
  m.states[3] = {false, Eigen::Vector3d::Zero(), {0, 0}};
  return m;
}

TEST(TrackComponents, TriangulatedTracksConnectTheirImages) {
  const TrackModel m = Model();
  const std::vector<char> all(6, 1);
  const auto c = TrackComponents(m, 6, all, true);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0], (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(c[1], (std::vector<int>{3, 4}));
  EXPECT_EQ(c[2], (std::vector<int>{5}));  // no track: a component of its own
}

TEST(TrackComponents, BeforeTriangulationEveryTrackConnects) {
  const auto c = TrackComponents(Model(), 5, std::vector<char>(5, 1), false);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0], (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(TrackComponents, NonMembersAndDroppedObservationsDoNotConnect) {
  TrackModel m = Model();
  m.states[0].kept = {1, 0};  // 0-1 no longer observed together
  std::vector<char> member(5, 1);
  member[4] = 0;
  const auto c = TrackComponents(m, 5, member, true);
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c[0], (std::vector<int>{1, 2}));
  const std::set<std::vector<int>> singles = {c[1], c[2]};
  EXPECT_EQ(singles, (std::set<std::vector<int>>{{0}, {3}}));
}

}  // namespace
}  // namespace evortho
