// SfM stage 7: the sparse points of the final model. A track becomes a
// point when at least two of its kept observations lie in registered
// images; its error is their mean reprojection error, its colour that of
// its first observation.
#pragma once

#include <cstdint>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"
#include "sfm/triangulate_tracks.h"

namespace evortho {

struct ModelPoints {
  std::vector<Point3D> points;       // tracks reference Image::image_id
  std::vector<double> heights_up_m;  // point heights (for the ground height)
  int64_t num_observations = 0;
  double rmse_px = 0;  // over the observations of the points
  double mean_track_length = 0;
};

ModelPoints CollectModelPoints(const TrackModel& model, const std::vector<ImageFeatures>& features,
                               const Scene& work, const std::vector<char>& registered);

}  // namespace evortho
