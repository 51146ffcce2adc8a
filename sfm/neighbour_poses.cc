#include "sfm/neighbour_poses.h"

#include <algorithm>
#include <cmath>

#include "core/logging.h"

namespace evortho {

std::vector<int> NearestRegisteredNeighbours(const Scene& work, const std::vector<char>& registered,
                                             double max_gap_s) {
  const int n = static_cast<int>(work.images.size());
  std::vector<int> out(n, -1);
  std::vector<int> by_time;
  for (int i = 0; i < n; ++i)
    if (work.images[i].prior.valid && std::isfinite(work.images[i].t_s)) by_time.push_back(i);
  std::sort(by_time.begin(), by_time.end(),
            [&](int a, int b) { return work.images[a].t_s < work.images[b].t_s; });
  std::vector<int> rank(n, -1);
  for (size_t k = 0; k < by_time.size(); ++k) rank[by_time[k]] = static_cast<int>(k);
  auto gnss = [&](int i) {
    return Eigen::Vector2d(work.images[i].prior.position_in_world.head<2>());
  };
  // Does i lie on j's line of travel? j's direction is taken on its side
  // away from i (towards i it may already be turning).
  auto same_leg = [&](int j, int i) {
    const int k = rank[j];
    const bool i_before = work.images[i].t_s < work.images[j].t_s;
    Eigen::Vector2d travel = Eigen::Vector2d::Zero();
    if (i_before && k + 1 < static_cast<int>(by_time.size()))
      travel = gnss(by_time[k + 1]) - gnss(j);
    if (!i_before && k > 0) travel = gnss(j) - gnss(by_time[k - 1]);
    const Eigen::Vector2d d = gnss(i) - gnss(j);
    if (travel.norm() < 0.5 || d.norm() < 0.5) return true;  // hovering or next to it
    return std::abs(travel.normalized().dot(d.normalized())) > std::cos(30 * M_PI / 180);
  };
  for (int i = 0; i < n; ++i) {
    const Image& im = work.images[i];
    if (registered[i] || !im.prior.valid || !std::isfinite(im.t_s)) continue;
    int best = -1;
    for (int j = 0; j < n; ++j) {
      const Image& r = work.images[j];
      if (!registered[j] || !r.prior.valid || !std::isfinite(r.t_s)) continue;
      if (std::abs(r.t_s - im.t_s) > max_gap_s) continue;
      if (!same_leg(j, i)) continue;
      if (best < 0 || std::abs(r.t_s - im.t_s) < std::abs(work.images[best].t_s - im.t_s)) best = j;
    }
    out[i] = best;
  }
  return out;
}

Rigid3d PoseFromNeighbour(const Scene& work, int i, int j, const Eigen::Quaterniond* own_rotation) {
  const Image& r = work.images[j];
  const Eigen::Vector3d offset = CenterInWorld(r.cam_from_world) - r.prior.position_in_world;
  const Eigen::Vector3d centre = work.images[i].prior.position_in_world + offset;
  const Eigen::Quaterniond q = own_rotation ? *own_rotation : r.cam_from_world.rotation;
  return Rigid3d(q, -(q * centre));
}

int PoseUnregisteredFromNeighbours(const Scene& work, const std::vector<char>& registered,
                                   double max_gap_s, const std::vector<char>& use_given_attitude,
                                   Scene* scene) {
  const std::vector<int> neighbour = NearestRegisteredNeighbours(work, registered, max_gap_s);
  int posed = 0;
  for (size_t i = 0; i < neighbour.size(); ++i) {
    const int j = neighbour[i];
    if (j < 0) continue;
    Image& im = scene->images[i];
    const Eigen::Quaterniond own = im.cam_from_world.rotation;
    const bool keep_own =
        i < use_given_attitude.size() && use_given_attitude[i] && im.attitude && im.HasPose();
    im.cam_from_world = PoseFromNeighbour(work, static_cast<int>(i), j, keep_own ? &own : nullptr);
    im.pose_source = PoseSource::kNeighbour;
    ++posed;
    LogInfo("sfm", Str() << im.name << " not registered: posed from " << work.images[j].name << " ("
                         << std::abs(work.images[j].t_s - im.t_s) << " s away)");
  }
  return posed;
}

int PoseFromNeighbours(double max_gap_s, bool use_given_attitudes, const Scene& work,
                       const std::vector<char>& registered, const std::vector<char>& placed,
                       const std::vector<char>& trusted, Scene* scene) {
  if (!(max_gap_s > 0)) return 0;
  const size_t n = registered.size();
  std::vector<char> own_attitude(n, 0);
  for (size_t i = 0; i < n; ++i)
    own_attitude[i] = use_given_attitudes && (!placed[i] || trusted[i]);
  return PoseUnregisteredFromNeighbours(work, registered, max_gap_s, own_attitude, scene);
}

}  // namespace evortho
