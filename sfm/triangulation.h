// Stage 5b of SfM: multi-view triangulation of tracks with checks.
//
// Linear (DLT) triangulation on undistorted normalised rays (Hartley &
// Zisserman, "Multiple View Geometry", 2nd ed., sec. 12.2), then checks of
// positive depth, the largest ray angle and the reprojection error in
// pixels. A robust variant drops the worst observation until all pass.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/camera.h"
#include "core/rigid3.h"

namespace evortho {

struct TriangulationOptions {
  // Minimum angle between any two viewing rays of a point (degrees).
  double min_angle_deg = 1.5;
  // Maximum reprojection error of each kept observation (px).
  double max_error_px = 4.0;
  bool Check(std::string* error) const;
};

// One view of a point: its camera, pose and observed (distorted) pixel.
struct TriangulationView {
  const Camera* camera = nullptr;
  const Rigid3d* cam_from_world = nullptr;
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
};

// DLT from >= 2 views; false if degenerate.
bool TriangulateDlt(const std::vector<TriangulationView>& views, Eigen::Vector3d* point_in_world);

// Reprojection error (px) of a point in one view; +inf behind the camera.
double ReprojectionErrorPx(const TriangulationView& view, const Eigen::Vector3d& point_in_world);

// Largest angle (degrees) between viewing rays of the point.
double MaxRayAngleDeg(const std::vector<TriangulationView>& views,
                      const Eigen::Vector3d& point_in_world);

// Triangulates and drops the worst view until every kept view is within
// max_error_px; `inlier` (resized to views.size()) marks kept views.
// Returns false when fewer than two views remain or the angle is too small.
bool TriangulateRobust(const TriangulationOptions& options,
                       const std::vector<TriangulationView>& views, Eigen::Vector3d* point_in_world,
                       std::vector<char>* inlier);

}  // namespace evortho
