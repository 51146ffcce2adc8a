// Split-merge surveys, step 3: balance, merge tiles, finish.
//
// Balance (once, after every part is built): one gain per part and channel
// from the mean levels of every pair of parts where both have data
// (least squares on log gains, a weak prior towards 1 fixing the level), so
// the part-level exposure difference is removed before blending.
//
// Merge (one job per tile, in any order and in parallel): tile T of the plan
// grid from every part whose mosaic covers it. Weights per pixel:
//   alpha x edge feather (distance to the part's no-data edge, ramp of
//   edge_feather_px) x max(1e-3, core ramp), the core ramp going from 0 to 1
//   across blend_width_m centred on the part's core border (the cut of the
//   plan), so a pixel is taken from the part whose core holds it, cross-
//   faded over a band at the cut. Every weight depends on the pixel's
//   position and on pixels within edge_feather_px of it only (the tile is
//   read with that margin): the result does not depend on the tile split.
// Parts are read through their alignment (survey_align.h): a part moved by
// it is resampled, so balance and tiles see one frame.
// Not done (issue 17, docs/scale.md): seams optimised in the overlaps,
// multiband blending across parts, a global per-frame exposure solve over
// all parts.
//
// Finish: every merged tile streamed into one tiled GeoTIFF on the plan grid
// and PLAN/survey.json (per-part counts, gains, residuals at shared images).
#pragma once

#include <array>
#include <string>
#include <vector>

#include "io/geotiff.h"

namespace evortho {

struct PartGainsOptions {
  int sample_step_px = 4;      // sample every N-th pixel of the overlaps
  double prior_weight = 0.01;  // of the log-gain prior, relative to the mean pair count
  bool Check(std::string* error) const;
};

struct PartGains {
  int channels = 0;                          // 3 (BGR) or 1
  std::vector<std::array<double, 3>> gains;  // per part and channel
  int num_pairs = 0;                         // pairs of parts with a common area
  // Largest relative level difference between two parts before / after.
  double max_step_before = 0, max_step_after = 0;
};

// Solves the gains and writes PLAN/part_gains.json (atomically).
PartGains BalanceParts(const PartGainsOptions& options, const std::string& plan_dir);
// PLAN/part_gains.json, or solves and writes it when missing.
PartGains ReadOrBalanceParts(const std::string& plan_dir);

struct MergeTileOptions {
  // Width of the cross-fade across a core border (m); <= 0 = half the
  // plan's overlap.
  double blend_width_m = 0;
  // Weight ramp from a part's no-data edge (px).
  int edge_feather_px = 16;
  // Apply the part gains (PLAN/part_gains.json, solved when missing).
  bool apply_gains = true;
  bool Check(std::string* error) const;
};

struct MergeTileSummary {
  int tile = 0;
  int num_parts = 0;  // parts with data in the tile
  int64_t covered_pixels = 0;
  std::string path;  // tiles/T.tif, or tiles/T.empty when nothing covers it
};

MergeTileSummary MergeTile(const MergeTileOptions& options, const std::string& plan_dir, int tile);

struct FinishOptions {
  GeoTiffWriterOptions geotiff;  // tile size from the plan; alpha on
  // Grids of more pixels than this are written as a GDAL VRT of the merged
  // tiles (the output's extension becomes .vrt; the tiles stay in PLAN/tiles)
  // instead of being copied into one GeoTIFF; 0 = never. An output path
  // ending in .vrt is always a VRT.
  int64_t vrt_above_px = 0;
  bool Check(std::string* error) const;
};

struct PartReport {
  int index = 0;
  int num_images = 0;
  int images_registered = 0;
  std::string mode_used;
  double seconds = 0;
  int64_t peak_rss_bytes = 0;
};

struct FinishSummary {
  std::string output_path;  // as written (.vrt when a VRT)
  bool vrt = false;
  std::string survey_json_path;
  int width = 0, height = 0, epsg = 0;
  int tiles_written = 0, tiles_empty = 0;
  std::vector<PartReport> parts;
  // Camera centres of the images two parts share, part against part.
  int shared_pairs = 0;
  double shared_median_h_m = 0, shared_max_h_m = 0;
  double shared_median_v_m = 0, shared_max_v_m = 0;
  // The same after the alignment (PLAN/part_align.json; "none" without it).
  std::string align_model = "none";
  double aligned_median_h_m = 0, aligned_max_h_m = 0;
  double seconds = 0;
  std::string BriefReport() const;
};

// Writes `output_path` from the merged tiles; throws evortho::Error naming
// the first tile that was not merged.
FinishSummary FinishSurvey(const FinishOptions& options, const std::string& plan_dir,
                           const std::string& output_path);

}  // namespace evortho
