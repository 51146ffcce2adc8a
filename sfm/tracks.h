// Stage 4 of SfM: feature tracks by union-find over verified matches
// (Moulon & Monasse, "Unordered feature tracking made fast and easy",
// CVMP 2012). Tracks that contain two keypoints of one image are dropped:
// they are inconsistent by construction.
#pragma once

#include <string>
#include <vector>

#include "sfm/matching.h"

namespace evortho {

struct TrackObservation {
  int image_idx = 0;  // index into scene.images
  int keypoint_idx = 0;
};
using Track = std::vector<TrackObservation>;

// A track across the bundle-adjustment rounds: its point, and which of its
// observations are kept (within the round's threshold).
struct TrackState {
  bool valid = false;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  std::vector<char> kept;  // per observation of the track
};

struct TrackOptions {
  // Tracks with fewer observations are dropped.
  int min_length = 2;
  bool Check(std::string* error) const;
};

struct TrackSummary {
  int num_tracks = 0;
  int num_dropped_conflicting = 0;  // hit an image twice
  double mean_length = 0;
};

// `num_keypoints[i]` = keypoints of image i.
std::vector<Track> BuildTracks(const TrackOptions& options, const std::vector<int>& num_keypoints,
                               const std::vector<TwoViewGeometry>& geometries,
                               TrackSummary* summary = nullptr);

}  // namespace evortho
