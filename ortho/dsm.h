// 2.5D surface models for orthorectification: gridded from the sparse SfM
// points (robust median per cell, outlier rejection against the local
// median, push-pull hole filling, Gaussian smoothing), or read from an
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

struct DsmOptions {
  // Cell size (m); <= 0: auto, twice the mean point spacing (at least 0.25 m).
  double cell_m = 0;
  // Points within a cell are reduced to their median height; cells whose
  // median deviates from the median of their 5x5 neighbourhood by more
  // than this (m) are treated as outliers (isolated spikes / pits).
  double outlier_threshold_m = 3.0;
  // Gaussian smoothing of the filled grid (sigma in cells; 0 = none).
  double smoothing_cells = 1.0;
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
HeightGrid LoadDsm(const std::string& path, const SiteFrame& site,
                   const Eigen::Vector2d& lo, const Eigen::Vector2d& hi,
                   double cell_m, DsmSummary* summary = nullptr);

// Writes a DSM as a Float32 GeoTIFF (nodata -9999) in EPSG `epsg`.
void WriteDsm(const std::string& path, const HeightGrid& grid, int epsg);

}  // namespace evortho
