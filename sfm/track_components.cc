#include "sfm/track_components.h"

#include <algorithm>
#include <functional>
#include <map>

namespace evortho {

std::vector<std::vector<int>> TrackComponents(const TrackModel& model, int n,
                                              const std::vector<char>& member, bool triangulated) {
  const std::vector<Track>& tracks = model.tracks;
  const std::vector<TrackState>& states = model.states;
  std::vector<int> parent(n);
  for (int i = 0; i < n; ++i) parent[i] = i;
  std::function<int(int)> find = [&](int i) {
    return parent[i] == i ? i : parent[i] = find(parent[i]);
  };
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (triangulated && !states[t].valid) continue;
    int first = -1;
    for (size_t k = 0; k < tracks[t].size(); ++k) {
      const int im = tracks[t][k].image_idx;
      if ((triangulated && !states[t].kept[k]) || !member[im]) continue;
      if (first < 0)
        first = im;
      else
        parent[find(im)] = find(first);
    }
  }
  std::map<int, std::vector<int>> components;
  for (int i = 0; i < n; ++i)
    if (member[i]) components[find(i)].push_back(i);
  std::vector<std::vector<int>> out;
  for (auto& [root, members] : components) out.push_back(std::move(members));
  std::sort(out.begin(), out.end(),
            [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

}  // namespace evortho
