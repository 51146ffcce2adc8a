#include "sfm/tracks.h"

#include <algorithm>
#include <numeric>
#include <unordered_map>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace {

class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n), rank_(n, 0) {
    std::iota(parent_.begin(), parent_.end(), 0);
  }
  size_t Find(size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];  // path halving
      x = parent_[x];
    }
    return x;
  }
  void Union(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (rank_[a] < rank_[b]) std::swap(a, b);
    parent_[b] = a;
    if (rank_[a] == rank_[b]) ++rank_[a];
  }

 private:
  std::vector<size_t> parent_;
  std::vector<uint8_t> rank_;
};

}  // namespace

bool TrackOptions::Check(std::string* error) const {
  if (min_length < 2) {
    if (error) *error = "tracks: min_length must be >= 2";
    return false;
  }
  return true;
}

std::vector<Track> BuildTracks(const TrackOptions& options, const std::vector<int>& num_keypoints,
                               const std::vector<TwoViewGeometry>& geometries,
                               TrackSummary* summary) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  const int n = static_cast<int>(num_keypoints.size());
  std::vector<size_t> offset(n + 1, 0);
  for (int i = 0; i < n; ++i) offset[i + 1] = offset[i] + num_keypoints[i];
  UnionFind uf(offset[n]);
  std::vector<char> touched(offset[n], 0);
  for (const auto& g : geometries) {
    for (const auto& m : g.inliers) {
      EVORTHO_CHECK(m.first < num_keypoints[g.image_a] && m.second < num_keypoints[g.image_b]);
      const size_t a = offset[g.image_a] + m.first;
      const size_t b = offset[g.image_b] + m.second;
      touched[a] = touched[b] = 1;
      uf.Union(a, b);
    }
  }
  std::unordered_map<size_t, int> root_to_track;
  std::vector<Track> tracks;
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < num_keypoints[i]; ++k) {
      const size_t node = offset[i] + k;
      if (!touched[node]) continue;
      const size_t root = uf.Find(node);
      auto it = root_to_track.find(root);
      if (it == root_to_track.end()) {
        it = root_to_track.emplace(root, static_cast<int>(tracks.size())).first;
        tracks.emplace_back();
      }
      tracks[it->second].push_back({i, k});
    }
  }
  // Observations are in image order, so a repeated image is adjacent.
  std::vector<Track> kept;
  int conflicting = 0;
  double total_len = 0;
  for (auto& t : tracks) {
    bool conflict = false;
    for (size_t k = 1; k < t.size(); ++k) conflict |= t[k].image_idx == t[k - 1].image_idx;
    if (conflict) {
      ++conflicting;
      continue;
    }
    if (static_cast<int>(t.size()) < options.min_length) continue;
    total_len += t.size();
    kept.push_back(std::move(t));
  }
  if (summary) {
    summary->num_tracks = static_cast<int>(kept.size());
    summary->num_dropped_conflicting = conflicting;
    summary->mean_length = kept.empty() ? 0 : total_len / kept.size();
  }
  LogInfo("tracks", Str() << kept.size() << " tracks (mean length "
                          << (kept.empty() ? 0 : total_len / kept.size()) << "), " << conflicting
                          << " conflicting dropped");
  return kept;
}

}  // namespace evortho
