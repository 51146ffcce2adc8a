// Stage 2 of SfM: which image pairs to match.
//
// With GNSS: the k nearest neighbours by horizontal distance (altitude
// ignored) within a search radius, as OpenSfM's matching_gps_neighbors /
// matching_gps_distance (default 150 m). Sequential neighbours in time (or
// file-name order) are always added. Images without a position are paired
// with every other image; with no positions at all this is exhaustive.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "core/scene.h"

namespace evortho {

struct PairSelectionOptions {
  // Nearest neighbours per image by horizontal GNSS distance.
  int num_neighbors = 12;
  // Neighbours farther than this (m, horizontal) are not paired.
  double max_distance_m = 150;
  // Each image is also paired with this many following images in time
  // (t_s, else file-name order). 0 = off.
  int num_sequential = 3;
  bool Check(std::string* error) const;
};

struct PairSelectionSummary {
  int num_pairs = 0;
  int num_with_position = 0;
  bool exhaustive = false;  // no positions at all
};

// Pairs of indices into scene.images, first < second, sorted, unique.
std::vector<std::pair<int, int>> SelectPairs(const PairSelectionOptions& options,
                                             const Scene& scene,
                                             PairSelectionSummary* summary = nullptr);

}  // namespace evortho
