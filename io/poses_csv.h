// Pose CSV in UTM: file,easting,northing,up,qw,qx,qy,qz (world_from_cam,
// world axes = UTM east/north/up), written by builds and read back by
// ReadPoses, which also accepts the simulator's truth layout
// sensor,t,easting,... matched by time.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"

namespace evortho {

// Writes posed images as file,easting,northing,up,qw,qx,qy,qz,source.
void WritePosesCsv(const Scene& scene, const std::string& path);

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
ReadPosesSummary ReadPoses(const ReadPosesOptions& options, const std::string& path, Scene* scene);

}  // namespace evortho
