#include "sfm/model_points.h"

#include <cmath>

#include "sfm/triangulation.h"

namespace evortho {

ModelPoints CollectModelPoints(const TrackModel& model, const std::vector<ImageFeatures>& features,
                               const Scene& work, const std::vector<char>& registered) {
  const std::vector<Track>& tracks = model.tracks;
  const std::vector<TrackState>& states = model.states;
  ModelPoints out;
  std::vector<Point3D>& points = out.points;
  double sq = 0;
  int64_t n_obs = 0;
  for (size_t t = 0; t < tracks.size(); ++t) {
    if (!states[t].valid) continue;
    Point3D pt;
    pt.xyz = states[t].xyz;
    double err_sum = 0;
    std::vector<double> errs;
    for (size_t k = 0; k < tracks[t].size(); ++k) {
      const auto& ob = tracks[t][k];
      if (!states[t].kept[k] || !registered[ob.image_idx]) continue;
      const Image& im = work.images[ob.image_idx];
      TriangulationView v{&work.cameras.at(im.camera_id), &im.cam_from_world,
                          features[ob.image_idx].keypoints[ob.keypoint_idx].cast<double>()};
      const double e = ReprojectionErrorPx(v, pt.xyz);
      errs.push_back(e);
      pt.track.push_back({im.image_id, ob.keypoint_idx});
    }
    if (pt.track.size() < 2) continue;
    for (double e : errs) {
      err_sum += e;
      sq += e * e;
    }
    n_obs += errs.size();
    pt.error_px = err_sum / errs.size();
    const auto& first = tracks[t].front();
    pt.color = features[first.image_idx].colors[first.keypoint_idx];
    out.heights_up_m.push_back(pt.xyz.z());
    points.push_back(std::move(pt));
  }
  out.num_observations = n_obs;
  out.rmse_px = n_obs ? std::sqrt(sq / n_obs) : 0;
  out.mean_track_length = points.empty() ? 0 : double(n_obs) / points.size();
  return out;
}

}  // namespace evortho
