// Kalibr camchain YAML (cam0, cam1, ...): camera_model pinhole, intrinsics
// [fu, fv, pu, pv], distortion_model radtan | equidistant | none,
// distortion_coeffs, resolution [w, h], optional T_cn_cnm1 (cam_n from
// cam_{n-1}, 4x4) and T_cam_imu (cam from imu, 4x4).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "core/rigid3.h"

namespace evortho {

struct KalibrCamera {
  std::string name;  // "cam0"
  Camera camera;
  std::optional<Rigid3d> cn_from_cnm1;  // T_cn_cnm1
  std::optional<Rigid3d> cam_from_imu;  // T_cam_imu
  std::string rostopic;
};

// Reads all camN entries in order. Throws evortho::Error naming the file and
// key for missing/invalid fields.
std::vector<KalibrCamera> ReadKalibrCamchain(const std::string& path);
std::vector<KalibrCamera> ParseKalibrCamchain(const std::string& text, const std::string& path);

// Writes a camchain atomically.
void WriteKalibrCamchain(const std::string& path, const std::vector<KalibrCamera>& cameras);
std::string FormatKalibrCamchain(const std::vector<KalibrCamera>& cameras);

}  // namespace evortho
