// Stage 8 of SfM: writing and reading models and poses.
//  - COLMAP text model (cameras.txt, images.txt, points3D.txt), see
//    https://colmap.github.io/format.html. COLMAP puts the centre of the
//    top-left pixel at (0.5, 0.5); evortho at (0, 0): principal points and
//    2D points are shifted by +0.5 on export.
//  - PLY sparse cloud (ASCII, x y z in the local ENU frame, RGB).
//  - Pose CSV in UTM: file,easting,northing,up,qw,qx,qy,qz (world_from_cam,
//    world axes = UTM east/north/up), read back by ReadPoses, which also
//    accepts the simulator's truth layout sensor,t,easting,... matched by
//    time.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"

namespace evortho {

// Writes the COLMAP text model into `dir` (created). With `features` (one
// per scene image) every keypoint is listed and POINT2D_IDX are keypoint
// indices; without, only the observed points are listed (projected from
// the 3D points) and tracks are re-indexed to them.
void WriteColmapText(const Scene& scene, const std::vector<ImageFeatures>* features,
                     const std::string& dir);

// Writes the 3D points as an ASCII PLY with colours.
void WritePly(const Scene& scene, const std::string& path);

// Writes posed images as file,easting,northing,up,qw,qx,qy,qz,source.
void WritePosesCsv(const Scene& scene, const std::string& path);

// Rotation from the UTM grid axes to the local ENU axes at a point given in
// ENU (meridian convergence, m), orthonormalised.
Eigen::Matrix3d EnuFromUtmRotation(const SiteFrame& site, const Eigen::Vector3d& enu);

struct ReadPosesOptions {
  // Rows of this sensor only (column "sensor"); empty = all rows.
  std::string sensor;
  // Time layout: a row matches an image if |t_row - t_image| <= this (s),
  // else the pose is interpolated between the bracketing rows.
  double max_time_offset_s = 0.002;
  bool interpolate = true;
  bool Check(std::string* error) const;
};

struct ReadPosesSummary {
  int num_rows = 0;
  int num_matched = 0;
  std::vector<std::string> unmatched;  // image names without a pose
  bool by_time = false;
};

// Sets cam_from_world and PoseSource::kGiven for every image with a pose in
// `path` (by file name, else by time). Throws evortho::Error naming the file
// and line for missing columns, bad numbers or non-unit quaternions.
ReadPosesSummary ReadPoses(const ReadPosesOptions& options, const std::string& path,
                           Scene* scene);

}  // namespace evortho
