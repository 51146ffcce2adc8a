// Camera orientation from aircraft/gimbal angles.
//
// Convention: DJI's gimbal angles (XMP GimbalYaw/Pitch/RollDegree,
// docs/formats.md): intrinsic z-y-x Euler angles of the camera in the local
// north-east-down frame, in degrees, with the camera's optical axis along
// the gimbal's x (forward) axis at zero pitch:
//   yaw   = heading, clockwise from north;
//   pitch = 0 looking at the horizon, positive up, -90 straight down;
//   roll  = about the optical axis, positive right side down.
// At nadir the image top points along the yaw (roll adds to it).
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

// Inverse of WorldFromCamRotation: WorldFromCamRotation of the result is
// the input for every rotation. The angles are not unique: straight down
// (pitch -90) the yaw takes the whole turn about the axis and the roll is 0.
Attitude AttitudeFromWorldFromCam(const Eigen::Matrix3d& world_from_cam);

}  // namespace evortho
