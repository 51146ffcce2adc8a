#include "sfm/direct_from_matches.h"

#include <map>
#include <utility>

namespace evortho {
namespace {

// A keypoint as an undistorted pinhole pixel relative to the principal
// point, focal (fx + fy) / 2 (as the direct pass's own ORB keypoints).
Eigen::Vector2f Ideal(const Camera& cam, const Eigen::Vector2f& px) {
  const Eigen::Vector3d ray = cam.CamFromImg(px.cast<double>());
  const double focal = 0.5 * (cam.fx + cam.fy);
  return Eigen::Vector2f(focal * ray.x() / ray.z(), focal * ray.y() / ray.z());
}

}  // namespace

std::vector<DirectPairMotion> PairMotionsFromMatches(
    const DirectGeorefOptions& options, const Scene& scene,
    const std::vector<ImageFeatures>& features, const std::vector<TwoViewGeometry>& geometries) {
  std::map<std::pair<int, int>, const TwoViewGeometry*> by_pair;
  for (const TwoViewGeometry& g : geometries)
    if (g.verified()) by_pair.emplace(std::make_pair(g.image_a, g.image_b), &g);
  const int n = static_cast<int>(scene.images.size());
  std::vector<DirectPairMotion> out;
  for (const auto& [a, b] : ImageMotionPairs(options, scene)) {
    if (a >= static_cast<int>(features.size()) || b >= static_cast<int>(features.size()) ||
        a >= n || b >= n)
      continue;
    bool swapped = false;
    auto it = by_pair.find({a, b});
    if (it == by_pair.end()) {
      it = by_pair.find({b, a});
      swapped = true;
    }
    if (it == by_pair.end()) continue;
    const Camera& cam_a = scene.cameras.at(scene.images[a].camera_id);
    const Camera& cam_b = scene.cameras.at(scene.images[b].camera_id);
    const ImageFeatures& fa = features[a];
    const ImageFeatures& fb = features[b];
    std::vector<Eigen::Vector2f> pa, pb;
    pa.reserve(it->second->inliers.size());
    pb.reserve(it->second->inliers.size());
    bool in_range = true;
    for (auto [ia, ib] : it->second->inliers) {
      if (swapped) std::swap(ia, ib);
      if (ia < 0 || ib < 0 || ia >= static_cast<int>(fa.size()) ||
          ib >= static_cast<int>(fb.size())) {
        in_range = false;
        break;
      }
      pa.push_back(Ideal(cam_a, fa.keypoints[ia]));
      pb.push_back(Ideal(cam_b, fb.keypoints[ib]));
    }
    if (!in_range) continue;
    std::optional<DirectPairMotion> m = FitPairMotion(pa, pb);
    if (!m) continue;
    m->a = a;
    m->b = b;
    out.push_back(*m);
  }
  return out;
}

}  // namespace evortho
