#include "sfm/plausibility.h"

#include <algorithm>
#include <cmath>

#include "core/attitude.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

PlausibilityCheck Implausible(PlausibilityOutcome outcome, const std::string& message) {
  return {outcome, message};
}

}  // namespace

PlausibilityCheck CheckPlausibility(const SfmOptions& options, const PlausibilityInputs& in) {
  const Scene& work = *in.work;
  const std::vector<char>& registered = *in.registered;
  const std::vector<char>& active = *in.active;
  const int n = static_cast<int>(registered.size());
  const int num_registered = static_cast<int>(std::count(registered.begin(), registered.end(), 1));
  for (const auto& [id, cam] : work.cameras) {
    const double f0 = in.camera_priors->at(id).fx;
    if (std::abs(cam.fx / f0 - 1) > options.max_focal_change)
      return Implausible(PlausibilityOutcome::kFocalMoved,
                         Str() << "implausible model: focal length moved from " << f0 << " to "
                               << cam.fx << " px (more than " << 100 * options.max_focal_change
                               << " %)");
  }
  {
    std::vector<double> claimed_h;
    for (int i = 0; i < n; ++i) {
      const GnssPrior& g = work.images[i].prior;
      if (registered[i] && g.valid && std::isfinite(g.sigma_m.x()) && std::isfinite(g.sigma_m.y()))
        claimed_h.push_back(
            std::sqrt(0.5 * (g.sigma_m.x() * g.sigma_m.x() + g.sigma_m.y() * g.sigma_m.y())));
    }
    if (2 * claimed_h.size() > size_t(num_registered)) {
      const double limit =
          options.max_gnss_misfit_factor * Median(claimed_h, 0) + options.max_gnss_misfit_offset_m;
      if (in.gnss_rms_h_m > limit)
        return Implausible(PlausibilityOutcome::kGnssMisfit,
                           Str() << "implausible model: camera centres miss the GNSS positions by "
                                 << in.gnss_rms_h_m << " m RMS horizontally, the receiver claims "
                                 << Median(claimed_h, 0) << " m (limit " << limit << " m)");
    }
  }
  std::vector<double> axis_change_deg;
  for (int i = 0; i < n; ++i) {
    // Only given attitudes (IMU, gimbal) are trusted; an assumed nadir is
    // not (caliterra_small looks 38 deg off nadir).
    // Attitudes the images already contradicted were reported and set aside.
    if (!registered[i] || !active[i] || !(*in.trusted_attitude)[i]) continue;
    const Eigen::Vector3d before = WorldFromCamRotation(*work.images[i].attitude).col(2);
    const Eigen::Vector3d after = OpticalAxisInWorld(work.images[i].cam_from_world);
    axis_change_deg.push_back(std::acos(std::clamp(before.dot(after), -1.0, 1.0)) * 180 / M_PI);
  }
  const double change = Median(axis_change_deg, 0);
  if (change > options.max_attitude_change_deg)
    return Implausible(PlausibilityOutcome::kAttitudeTurned,
                       Str() << "implausible model: optical axes turned by " << change
                             << " deg (median) from the given attitudes (limit "
                             << options.max_attitude_change_deg << " deg)");
  return {};
}

}  // namespace evortho
