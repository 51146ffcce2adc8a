// Visibility of surface points from a camera over a 2.5D surface (DSM): the
// occlusion test of a true orthophoto. A ground cell next to a building is
// hidden from the frames that look at it past the building; sampling those
// frames there puts the wall or the roof on the ground (a "ghost"). The test
// marches along the ray from the surface point to the camera centre on the
// DSM grid (Amhar, Jansa & Ries, "The generation of true orthophotos using a
// 3D building model in conjunction with a conventional DTM", IAPRS 32(4),
// 1998; ray tracing variant of their visibility analysis), skipping blocks
// whose maximum height the ray already clears.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/geodesy.h"
#include "ortho/surface.h"

namespace evortho {

struct VisibilityOptions {
  // Occlusion test for DSM surfaces (a plane occludes nothing: never tested).
  bool enabled = true;
  // March step along the ray's horizontal projection, in DSM cells.
  double step_cells = 0.5;
  // Smallest march step (m), so a very fine DSM (5 cm) does not cost
  // hundreds of samples per ray.
  double min_step_m = 0.1;
  // The ray counts as blocked only where the DSM is this much above it (m):
  // tolerance for bilinear interpolation on the point's own cell.
  double clearance_m = 0.25;
  // Side of the finest blocks of the max-height pyramid used to skip
  // (cells); each coarser level groups 4 x 4 blocks.
  int block_cells = 8;

  bool Check(std::string* error) const;
};

struct VisibilityStats {
  int64_t rays = 0;      // occlusion tests
  int64_t occluded = 0;  // of which blocked
};

// Occlusion of points by a DSM (HeightGrid in UTM). Points and camera
// centres are given in the site's ENU frame and mapped to UTM by a
// quadratic fit of SiteFrame::UtmFromEnu over the grid (exact to well
// below a millimetre over a survey site). Thread-safe.
class DsmOcclusion {
 public:
  DsmOcclusion(const VisibilityOptions& options, const HeightGrid& grid, const SiteFrame& site);

  // True when the straight segment from the surface point `point_enu` to
  // the camera centre `center_enu` passes below the DSM (by more than
  // clearance_m) somewhere after its first march step.
  bool Occluded(const Eigen::Vector3d& point_enu, const Eigen::Vector3d& center_enu) const;
  // Same with both ends already in UTM (e, n, height).
  bool OccludedUtm(const Eigen::Vector3d& point_utm, const Eigen::Vector3d& center_utm) const;

  Eigen::Vector3d UtmOfEnu(const Eigen::Vector3d& enu) const;
  // Largest residual (m) of the ENU -> UTM fit at its sample points.
  double fit_residual_m() const { return fit_residual_m_; }
  VisibilityStats stats() const { return {rays_.load(), occluded_.load()}; }

 private:
  VisibilityOptions options_;
  const HeightGrid& grid_;
  double step_m_ = 0.1;
  double max_height_ = 0;
  cv::Mat block_max_;  // CV_64F, max height over each block (+1 cell border)
  struct Level {
    int cells = 0;  // block side in DSM cells
    cv::Mat max;    // CV_64F
  };
  std::vector<Level> levels_;  // block_max_, then 4x coarser each
  // utm = coef_ * [1, x, y, z, x^2, y^2, x y, z x, z y] (x, y scaled)
  Eigen::Matrix<double, 3, 9> coef_;
  double scale_ = 1;  // of the fit's x, y features (m)
  double fit_residual_m_ = 0;
  mutable std::atomic<int64_t> rays_{0};
  mutable std::atomic<int64_t> occluded_{0};
};

}  // namespace evortho
