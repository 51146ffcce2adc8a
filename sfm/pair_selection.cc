#include "sfm/pair_selection.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

bool PairSelectionOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "pairs: " + m;
    return false;
  };
  if (num_neighbors < 0) return fail("num_neighbors must be >= 0");
  if (!(max_distance_m > 0)) return fail("max_distance_m must be > 0");
  if (num_sequential < 0) return fail("num_sequential must be >= 0");
  return true;
}

std::vector<std::pair<int, int>> SelectPairs(const PairSelectionOptions& options,
                                             const Scene& scene, PairSelectionSummary* summary) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  const int n = static_cast<int>(scene.images.size());
  std::set<std::pair<int, int>> pairs;
  auto add = [&](int a, int b) {
    if (a == b) return;
    pairs.emplace(std::min(a, b), std::max(a, b));
  };
  std::vector<int> with_pos, without_pos;
  for (int i = 0; i < n; ++i) {
    const auto& p = scene.images[i].prior;
    if (p.valid && p.position_in_world.allFinite())
      with_pos.push_back(i);
    else
      without_pos.push_back(i);
  }
  // kNN by horizontal distance among images with a position (O(n^2 log n) is
  // fine for thousands of images).
  for (int i : with_pos) {
    const Eigen::Vector2d pi = scene.images[i].prior.position_in_world.head<2>();
    std::vector<std::pair<double, int>> d;
    for (int j : with_pos) {
      if (j == i) continue;
      const double dist = (scene.images[j].prior.position_in_world.head<2>() - pi).norm();
      if (dist <= options.max_distance_m) d.emplace_back(dist, j);
    }
    const size_t k = std::min<size_t>(options.num_neighbors, d.size());
    std::partial_sort(d.begin(), d.begin() + k, d.end());
    for (size_t m = 0; m < k; ++m) add(i, d[m].second);
  }
  for (int i : without_pos)
    for (int j = 0; j < n; ++j) add(i, j);
  // Sequential neighbours.
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  bool all_times = true;
  for (const auto& im : scene.images) all_times &= std::isfinite(im.t_s);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    if (all_times) return scene.images[a].t_s < scene.images[b].t_s;
    return scene.images[a].name < scene.images[b].name;
  });
  for (int r = 0; r < n; ++r)
    for (int s = 1; s <= options.num_sequential && r + s < n; ++s) add(order[r], order[r + s]);

  std::vector<std::pair<int, int>> out(pairs.begin(), pairs.end());
  if (summary) {
    summary->num_pairs = static_cast<int>(out.size());
    summary->num_with_position = static_cast<int>(with_pos.size());
    summary->exhaustive = with_pos.empty();
  }
  LogInfo("pairs", Str() << out.size() << " candidate pairs for " << n << " images ("
                         << with_pos.size() << " with GNSS"
                         << (with_pos.empty() ? ", exhaustive" : "") << ")");
  return out;
}

}  // namespace evortho
