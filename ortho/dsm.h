// 2.5D surface models for orthorectification: gridded from the sparse SfM
// points (robust median per cell, outlier rejection against the local
// median unless supported by neighbours at the same height, push-pull hole
// filling, edge-preserving median filter), or read from an
// external DSM GeoTIFF in any CRS (reprojected with GDALWarp onto a UTM grid).
//
// Heights are in the UTM z system of SiteFrame (the GNSS height reference);
// an external DSM must use the same vertical reference (e.g. both
// ellipsoidal): no geoid model is applied.
#pragma once

#include <string>

#include <Eigen/Core>

#include "core/scene.h"
#include "ortho/surface.h"

namespace evortho {

// How cells without points (after outlier rejection) are filled.
enum class DsmFill {
  kPushPull,  // smooth membrane over the holes (averages roof and ground)
  kLowest,    // grown from the valid neighbours, taking the lowest: a hole
              // between a roof and the ground becomes ground, a hole inside
              // a roof stays roof (no ramps into the ground around buildings)
  kNearest,   // the value of the nearest valid cell (steps stay steps)
};

struct DsmOptions {
  // Cell size (m); <= 0: auto, `auto_cell_spacings` x the mean point
  // spacing (at least 0.25 m).
  double cell_m = 0;
  double auto_cell_spacings = 2.0;
  // Points within a cell are reduced to this quantile of their heights (0.5
  // = median; higher keeps roof edges on the roof in mixed cells); cells
  // whose value deviates from the median of their 5x5 neighbourhood by
  // more than outlier_threshold_m (m) are treated as outliers (isolated
  // spikes / pits).
  double cell_quantile = 0.5;
  double outlier_threshold_m = 1.0;
  // A cell with at least this many valid 5x5 neighbours within
  // outlier_threshold_m of it is kept even when it deviates from their
  // median (a sparsely matched roof among ground cells); 0 = always test.
  int min_support = 3;
  DsmFill fill = DsmFill::kPushPull;
  // Edge-preserving median filter of the filled grid (window side in
  // cells: 0 = none, 3 or 5).
  int median_filter_cells = 3;
  // Gaussian smoothing of the filled grid (sigma in cells; 0 = none).
  // Smooths across height jumps: roof edges become ramps.
  double smoothing_cells = 0.0;
  // Margin around the points' extent (m).
  double margin_m = 5.0;
  // Largest grid (cells) accepted.
  int max_cells = 16 << 20;

  bool Check(std::string* error) const;
};

struct DsmSummary {
  int cols = 0;
  int rows = 0;
  double cell_m = 0;
  int num_points = 0;
  int cells_with_points = 0;
  int outlier_cells = 0;
  double coverage = 0;  // fraction of the requested extent with DSM data
  std::string source;   // "points" or the file path
};

// DSM from scene.points. Throws evortho::Error with fewer than 10 points.
HeightGrid BuildDsmFromPoints(const DsmOptions& options, const Scene& scene,
                              DsmSummary* summary = nullptr);

// External DSM (any CRS GDAL knows) warped onto a UTM grid of the site's
// zone covering [lo, hi] (UTM, m) with cells of `cell_m` (<= 0: the DSM's
// own resolution, converted to metres approximately). Throws evortho::Error
// when the file has no CRS, or does not cover the extent at all.
HeightGrid LoadDsm(const std::string& path, const SiteFrame& site, const Eigen::Vector2d& lo,
                   const Eigen::Vector2d& hi, double cell_m, DsmSummary* summary = nullptr);

// Height errors of a DSM against a reference DSM, split into ground and
// elevated (roof) cells of the reference.
struct DsmErrorStats {
  double ground_m = 0;         // median reference height (the ground level)
  int64_t ground_cells = 0;    // reference cells <= ground_m + threshold
  int64_t elevated_cells = 0;  // reference cells above it
  double rmse_ground_m = 0, rmse_elevated_m = 0;
  double bias_ground_m = 0, bias_elevated_m = 0;  // mean (dsm - reference)
  // Fraction of cells with |dsm - reference| <= tolerance.
  double within_ground = 0, within_elevated = 0;
};

// Compares `dsm` (bilinear, as the ortho samples it) with `reference`
// heights at the reference's cell centres (UTM, same grid convention);
// cells where either has no data are skipped. Cells above the reference's
// median by more than `threshold_m` count as elevated.
DsmErrorStats CompareDsm(const HeightGrid& dsm, const HeightGrid& reference,
                         double threshold_m = 1.0, double tolerance_m = 0.5);

// Writes a DSM as a Float32 GeoTIFF (nodata -9999) in EPSG `epsg`.
void WriteDsm(const std::string& path, const HeightGrid& grid, int epsg);

}  // namespace evortho
