#include "sfm/triangulate_tracks.h"

#include <omp.h>

#include <algorithm>

namespace evortho {

void RefreshTrack(const TriangulationOptions& tri_options, double threshold_px, const Track& track,
                  const Scene& scene, const std::vector<char>& active,
                  const std::vector<ImageFeatures>& features, TrackState* state) {
  std::vector<TriangulationView> views;
  std::vector<int> view_obs;
  for (size_t k = 0; k < track.size(); ++k) {
    const auto& ob = track[k];
    if (!active[ob.image_idx]) continue;
    const Image& im = scene.images[ob.image_idx];
    TriangulationView v;
    v.camera = &scene.cameras.at(im.camera_id);
    v.cam_from_world = &im.cam_from_world;
    v.pixel = features[ob.image_idx].keypoints[ob.keypoint_idx].cast<double>();
    views.push_back(v);
    view_obs.push_back(static_cast<int>(k));
  }
  state->kept.assign(track.size(), 0);
  if (views.size() < 2) {
    state->valid = false;
    return;
  }
  if (state->valid) {
    int n_kept = 0;
    std::vector<TriangulationView> kept_views;
    for (size_t v = 0; v < views.size(); ++v) {
      if (ReprojectionErrorPx(views[v], state->xyz) <= threshold_px) {
        state->kept[view_obs[v]] = 1;
        kept_views.push_back(views[v]);
        ++n_kept;
      }
    }
    if (n_kept >= 2 && MaxRayAngleDeg(kept_views, state->xyz) >= tri_options.min_angle_deg) return;
  }
  TriangulationOptions o = tri_options;
  o.max_error_px = threshold_px;
  std::vector<char> inlier;
  state->valid = TriangulateRobust(o, views, &state->xyz, &inlier);
  state->kept.assign(track.size(), 0);
  if (state->valid)
    for (size_t v = 0; v < views.size(); ++v) state->kept[view_obs[v]] = inlier[v];
}

void TriangulateTracks(const TriangulationOptions& options, double threshold,
                       const std::vector<ImageFeatures>& features, const std::vector<char>& active,
                       Scene* work_scene, TrackModel* model) {
  const int threads = std::max(1, omp_get_max_threads());
  const std::vector<Track>& tracks = model->tracks;
  std::vector<TrackState>& states = model->states;
  Scene& work = *work_scene;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
  for (int t = 0; t < static_cast<int>(tracks.size()); ++t)
    RefreshTrack(options, threshold, tracks[t], work, active, features, &states[t]);
  // Scene points and observations from the valid tracks.
  work.points.clear();
  model->observations.clear();
  model->point_track.clear();
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (!states[t].valid) continue;
    const int p = static_cast<int>(work.points.size());
    Point3D pt;
    pt.xyz = states[t].xyz;
    work.points.push_back(pt);
    model->point_track.push_back(static_cast<int>(t));
    for (size_t k = 0; k < tracks[t].size(); ++k)
      if (states[t].kept[k])
        model->observations.push_back(
            {tracks[t][k].image_idx, p,
             features[tracks[t][k].image_idx].keypoints[tracks[t][k].keypoint_idx].cast<double>()});
  }
}

}  // namespace evortho
