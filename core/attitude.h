// Camera orientation from aircraft/gimbal angles.
//
// Convention (DJI gimbal style, documented in docs/formats.md):
//   yaw   = heading of the image top, degrees clockwise from north;
//   pitch = 0 looking at the horizon, -90 looking straight down (nadir);
//   roll  = rotation about the optical axis, degrees, positive clockwise as
//           seen by the camera.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace evortho {

struct Attitude {
  double yaw_deg = 0;
  double pitch_deg = -90;
  double roll_deg = 0;
};

// world_from_cam rotation (world = ENU) for the given attitude.
Eigen::Matrix3d WorldFromCamRotation(const Attitude& attitude);

// Inverse of WorldFromCamRotation (up to the gimbal-lock case pitch = -90,
// where yaw absorbs roll).
Attitude AttitudeFromWorldFromCam(const Eigen::Matrix3d& world_from_cam);

}  // namespace evortho
