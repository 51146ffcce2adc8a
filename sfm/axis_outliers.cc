#include "sfm/axis_outliers.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

constexpr const char* kStage = "sfm";

}  // namespace

int RejectAxisOutliers(double max_axis_deviation_deg, const Scene& work,
                       std::vector<char>* registered_flags, RegistrationLog* log_out) {
  std::vector<char>& registered = *registered_flags;
  RegistrationLog& log = *log_out;
  const int n = static_cast<int>(registered.size());
  int num_axis_outliers = 0;
  std::map<int, std::vector<int>> by_camera;
  for (int i = 0; i < n; ++i)
    if (registered[i]) by_camera[work.images[i].camera_id].push_back(i);
  auto axis_of = [&](int i) { return OpticalAxisInWorld(work.images[i].cam_from_world); };
  for (const auto& [camera_id, members] : by_camera) {
    if (members.size() < 5) continue;
    std::vector<double> xs, ys, zs;
    for (int i : members) {
      const Eigen::Vector3d a = axis_of(i);
      xs.push_back(a.x());
      ys.push_back(a.y());
      zs.push_back(a.z());
    }
    // The component-wise median: robust while most images are right.
    const Eigen::Vector3d median_axis =
        Eigen::Vector3d(Median(xs, 0), Median(ys, 0), Median(zs, 0)).normalized();
    for (int i : members) {
      const double deviation_deg =
          std::acos(std::clamp(axis_of(i).dot(median_axis), -1.0, 1.0)) * 180 / M_PI;
      if (deviation_deg <= max_axis_deviation_deg) continue;
      registered[i] = 0;
      log.Decide(i, UnregisteredReason::kAxisOutlier,
                 Str() << deviation_deg << " deg from its camera's median axis");
      ++num_axis_outliers;
      LogWarning(kStage, Str() << work.images[i].name << " unregistered: its optical axis is "
                               << deviation_deg << " deg from the median of camera " << camera_id
                               << " (limit " << max_axis_deviation_deg << " deg)");
    }
  }
  return num_axis_outliers;
}

}  // namespace evortho
