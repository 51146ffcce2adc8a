// SfM stage 6, before and between bundle-adjustment rounds: every track is
// re-checked against the current poses (observations within the round's
// threshold kept, the point re-triangulated when fewer than two remain or
// their rays meet at too small an angle), then the scene's points and the
// observations of the adjustment are rebuilt from the valid tracks.
#pragma once

#include <vector>

#include "core/scene.h"
#include "sfm/bundle_adjustment.h"
#include "sfm/features.h"
#include "sfm/tracks.h"
#include "sfm/triangulation.h"

namespace evortho {

// The tracks of a model and what the current poses make of them.
struct TrackModel {
  std::vector<Track> tracks;
  std::vector<TrackState> states;  // one per track
  // From the last TriangulateTracks: one observation per kept track
  // observation (point_idx into Scene::points), and the track of each point.
  std::vector<BaObservation> observations;
  std::vector<int> point_track;
};

// Re-checks one track against the current poses of the `active` images:
// keeps observations within `threshold_px`; re-triangulates (DLT, dropping
// the worst view until consistent) when fewer than two remain.
void RefreshTrack(const TriangulationOptions& options, double threshold_px, const Track& track,
                  const Scene& scene, const std::vector<char>& active,
                  const std::vector<ImageFeatures>& features, TrackState* state);

// RefreshTrack for every track (OpenMP), then work->points and
// model->observations / point_track from the valid tracks.
void TriangulateTracks(const TriangulationOptions& options, double threshold_px,
                       const std::vector<ImageFeatures>& features, const std::vector<char>& active,
                       Scene* work, TrackModel* model);

}  // namespace evortho
