// Time-stamped sensor samples shared by the recording readers (io/) and the
// prepare stages (events/). Times are seconds on the recording's common clock.
#pragma once

#include <limits>

#include <Eigen/Core>

namespace evortho {

struct ImuRateSample {
  double t_s = 0;
  Eigen::Vector3d omega_rad_s = Eigen::Vector3d::Zero();  // body rates
  // Specific force; NaN when the recording holds rates only.
  Eigen::Vector3d accel_m_s2 = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
};

struct RangeSample {
  double t_s = 0;
  double range_m = 0;  // distance to ground; <= 0 or non-finite = no return
};

}  // namespace evortho
