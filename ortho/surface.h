// The ground surface the orthomosaic is projected onto: a plane in the world
// (ENU) frame, or a 2.5D height grid (DSM) on a UTM-aligned grid.
//
// Heights: the plane is z = a + b x + c y in ENU. A DSM stores heights of the
// same kind as SiteFrame's UTM third coordinate (origin.alt_m + ENU up near
// the origin, i.e. the height system of the GNSS input); a cell's ENU point is
// found from its UTM (E, N) and height, so the earth curvature between UTM and
// the tangent plane is handled exactly (see OrthoGrid).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/scene.h"
#include "io/geotiff.h"

namespace evortho {

// A height grid aligned with UTM: cell (col, row) centre at
// (x0 + (col + 0.5) * cell_m, y0 - (row + 0.5) * cell_m). NaN = no data.
struct HeightGrid {
  double x0 = 0, y0 = 0;  // UTM of the top-left corner (m)
  double cell_m = 1;      // cell size (m)
  cv::Mat heights;        // CV_64F, rows x cols, height in the UTM z system

  bool empty() const { return heights.empty(); }
  // Bilinear height at UTM (e, n); NaN outside or next to no-data cells.
  double HeightAt(double e, double n) const;
  GeoTransform Geotransform() const { return {x0, cell_m, 0, y0, 0, -cell_m}; }
};

class Surface {
 public:
  // A horizontal plane z = up_m in ENU.
  static Surface Plane(double up_m);
  // A general plane z = a + b x + c y in ENU.
  static Surface Plane(double a, double b, double c);
  // A DSM; where it has no data, `fallback_up_m` (ENU plane) is used.
  static Surface Dsm(HeightGrid grid, double fallback_up_m);

  bool is_dsm() const { return !grid_.empty(); }
  const HeightGrid& grid() const { return grid_; }
  const Eigen::Vector3d& plane() const { return plane_; }

  // ENU up (m) of the surface on the vertical through UTM (e, n). (x, y) is
  // the ENU horizontal position of that vertical and z_ref its ENU up at
  // the UTM height h_ref (from OrthoGrid). `from_dsm` tells whether the DSM
  // answered (false: plane or fallback).
  double Up(double e, double n, double x, double y, double z_ref, double h_ref,
            bool* from_dsm = nullptr) const {
    if (!grid_.empty()) {
      const double h = grid_.HeightAt(e, n);
      if (h == h) {  // not NaN
        if (from_dsm) *from_dsm = true;
        return z_ref + (h - h_ref);
      }
    }
    if (from_dsm) *from_dsm = false;
    return plane_[0] + plane_[1] * x + plane_[2] * y;
  }
  // Plane / fallback height at ENU (x, y).
  double PlaneUp(double x, double y) const { return plane_[0] + plane_[1] * x + plane_[2] * y; }

 private:
  Eigen::Vector3d plane_ = Eigen::Vector3d::Zero();  // a, b, c
  HeightGrid grid_;
};

struct PlaneFitOptions {
  // Minimum number of sparse points to fit a plane (else ground_up_m).
  int min_points = 30;
  // RANSAC inlier threshold (m) on the vertical distance.
  double inlier_threshold_m = 0.5;
  // RANSAC iterations.
  int iterations = 500;
  // Largest accepted tilt of the fitted plane (deg); steeper = rejected.
  double max_tilt_deg = 15;
  // Least fraction of the points within inlier_threshold_m of the plane.
  // Below, the points do not lie on one plane (a tilted block, relief,
  // noise) and a plane through a few hundred of them would decide the
  // mosaic's scale: the fit is weak and the flat fallback is used.
  double min_inlier_fraction = 0.2;
  // Fixed seed for reproducible fits.
  unsigned seed = 7;

  bool Check(std::string* error) const;
};

struct PlaneFitSummary {
  bool fitted = false;  // false: fell back to ground_up_m
  bool weak = false;    // a plane was found but on too few points
  int num_points = 0;
  int num_inliers = 0;                              // of the fitted plane (also when weak)
  Eigen::Vector3d plane = Eigen::Vector3d::Zero();  // z = a + b x + c y
  double rms_m = 0;                                 // inlier vertical RMS
  std::string message;                              // why it fell back
};

// Robust ground plane: RANSAC on the points (vertical distances) refined by
// least squares on the inliers. Falls back to z = scene.ground_up_m (then to
// the median point height; throws evortho::Error if nothing is known) when
// there are too few points, no plane within the tilt limit or a weak one.
PlaneFitSummary FitGroundPlane(const PlaneFitOptions& options, const Scene& scene);

}  // namespace evortho
