#include "core/attitude.h"

#include <cmath>

namespace evortho {
namespace {
constexpr double kDegToRad = 3.14159265358979323846 / 180.0;
}

Eigen::Matrix3d WorldFromCamRotation(const Attitude& a) {
  const double yaw = a.yaw_deg * kDegToRad;
  const double pitch = a.pitch_deg * kDegToRad;
  const double roll = a.roll_deg * kDegToRad;
  const Eigen::Vector3d forward(std::sin(yaw), std::cos(yaw), 0);
  const Eigen::Vector3d right(std::cos(yaw), -std::sin(yaw), 0);
  const Eigen::Vector3d up(0, 0, 1);
  // Pitch about the right axis: optical axis z and image-down axis y.
  const Eigen::Vector3d z = std::cos(pitch) * forward + std::sin(pitch) * up;
  const Eigen::Vector3d y = std::sin(pitch) * forward - std::cos(pitch) * up;
  const Eigen::Vector3d x = right;
  // Roll about the optical axis.
  const Eigen::Vector3d xr = std::cos(roll) * x + std::sin(roll) * y;
  const Eigen::Vector3d yr = -std::sin(roll) * x + std::cos(roll) * y;
  Eigen::Matrix3d r;
  r.col(0) = xr;
  r.col(1) = yr;
  r.col(2) = z;
  return r;
}

Attitude AttitudeFromWorldFromCam(const Eigen::Matrix3d& r) {
  const Eigen::Vector3d z = r.col(2);
  Attitude a;
  a.pitch_deg = std::asin(std::max(-1.0, std::min(1.0, z.z()))) / kDegToRad;
  // Yaw from the optical axis' horizontal direction and the rest as a roll
  // about the axis: exact for any tilt, however close to nadir (taking the
  // yaw from the image top there instead would leave the axis a tilt x
  // roll off). Straight down or up the yaw takes the whole turn.
  if (std::hypot(z.x(), z.y()) > 1e-9) {
    a.yaw_deg = std::atan2(z.x(), z.y()) / kDegToRad;
  } else {
    const Eigen::Vector3d top = z.z() < 0 ? Eigen::Vector3d(-r.col(1)) : Eigen::Vector3d(r.col(1));
    a.yaw_deg = std::atan2(top.x(), top.y()) / kDegToRad;
  }
  const Attitude no_roll{a.yaw_deg, a.pitch_deg, 0};
  const Eigen::Matrix3d r0 = WorldFromCamRotation(no_roll);
  const Eigen::Matrix3d rel = r0.transpose() * r;  // rotation about z
  a.roll_deg = std::atan2(rel(1, 0), rel(0, 0)) / kDegToRad;
  return a;
}

}  // namespace evortho
