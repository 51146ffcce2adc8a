// Split-merge surveys (issue 17), step 1: the plan. The images of a frames
// folder are split into overlapping parts by their GNSS positions and the
// output grid (CRS, resolution, tile size, extent) is fixed once, so that
// every part renders onto the same cells and a tile can be merged from the
// parts alone (docs/scale.md).
//
// Split: recursive cuts of the positions at a quantile along the longer axis
// of their bounding box (the median for an even number of parts), each side
// getting parts in proportion to its images; ties broken by file name, so
// the same input always gives the same plan. A cut leaves every part a
// rectangular "core" (the cells of the split tile the plane); a part's images
// are those whose position lies within overlap_m of its core.
//
// Layout of PLAN/: plan.json (below), parts/K/images.txt (one file name a
// line), and what the later steps write (parts/K/, tiles/, slurm/).
#pragma once

#include <array>
#include <limits>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/frames_folder.h"

namespace evortho {

struct SurveyPlanOptions {
  // Parts of at most this many images, overlap included (0 = use num_parts).
  int max_images_per_part = 0;
  // Exactly this many parts (0 = use max_images_per_part); one of the two.
  int num_parts = 0;
  // How far (m) a part takes images beyond its core on each cut side;
  // <= 0 = the median footprint size (long side on the ground), so that two
  // neighbours share a band of two footprints of images.
  double overlap_m = 0;
  // Output cell size (m); <= 0 = the median GSD of the direct poses.
  double resolution_m = 0.01;
  // Output tile size (px): the parts' GeoTIFF blocks and the merge unit.
  int tile_size_px = 512;
  // Ground margin around the footprints' union for the grid (m; the SfM
  // poses of the parts move the footprints a little); < 0 = 10 % of the
  // footprint size.
  double extent_margin_m = -1;
  // The frames folder's GNSS file and camera (as for build; empty = the
  // folder's own), recorded in the plan for the parts.
  FramesFolderOptions input;
  // Also draw the plan to PLAN/plan.png (DrawSurveyPlan), at most this many
  // pixels on its long side; 0 = no picture.
  int picture_max_px = 0;

  bool Check(std::string* error) const;
};

// The output grid every part renders on: cell (col, row) has its top-left
// corner at (x0_m + col * resolution_m, y0_m - row * resolution_m) in EPSG.
struct PlanGrid {
  int epsg = 0;
  double x0_m = 0, y0_m = 0;
  double resolution_m = 0;
  int width_px = 0, height_px = 0;
  int tile_size_px = 512;
  int tiles_x() const { return (width_px + tile_size_px - 1) / tile_size_px; }
  int tiles_y() const { return (height_px + tile_size_px - 1) / tile_size_px; }
  int num_tiles() const { return tiles_x() * tiles_y(); }
};

struct PlanPart {
  int index = 0;
  // Core rectangle in the grid's UTM (min E, min N, max E, max N); sides on
  // the outside of the survey are infinite (no neighbour there).
  std::array<double, 4> core_m = {
      -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
      std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
  int num_core_images = 0;
  std::vector<std::string> images;  // file names, sorted, overlap included
};

struct SurveyPlan {
  static constexpr int kFormatVersion = 1;
  std::string frames_dir;  // absolute
  std::string gnss_path;   // as given (absolute), empty = the folder's
  std::string camera_path;
  PlanGrid grid;
  double footprint_m = 0;  // median footprint long side on the ground
  double overlap_m = 0;
  int num_images = 0;
  std::vector<PlanPart> parts;
};

struct SurveyPlanSummary {
  SurveyPlan plan;
  std::string plan_path;     // PLAN/plan.json
  std::string picture_path;  // PLAN/plan.png, or empty
  int max_part_images = 0;
  double median_gsd_m = 0;
  double seconds = 0;
  std::string BriefReport() const;
};

// Plans `frames_dir` into `plan_dir` (created; plan.json and the image
// lists replaced). Throws evortho::Error naming the file and field for bad
// input: no GNSS positions, fewer images than parts, a part limit the
// overlap cannot meet.
SurveyPlanSummary PlanSurvey(const SurveyPlanOptions& options, const std::string& frames_dir,
                             const std::string& plan_dir);

// The split alone (positions in metres, names to break ties): parts with
// their cores and image indices into `names`. Exposed for tests.
struct SplitResult {
  std::vector<std::array<double, 4>> cores;
  std::vector<std::vector<int>> members;  // sorted image indices per part
  std::vector<int> num_core;
};
SplitResult SplitPositions(const std::vector<std::array<double, 2>>& positions_m,
                           const std::vector<std::string>& names, int num_parts, double overlap_m);

// The plan as a picture (BGR, the grid scaled to at most max_px on its long
// side, north up): tile lines (gray), each part's core tinted in its colour
// with its overlap region (core grown by overlap_m) outlined in the same
// colour and its index at the core's centre, and the image positions (plan
// UTM) as dots in the colour of their core's part, ringed black when two or
// more parts take them.
cv::Mat DrawSurveyPlan(const SurveyPlan& plan,
                       const std::vector<std::array<double, 2>>& positions_m,
                       const std::vector<std::string>& names, int max_px);
// The colour DrawSurveyPlan gives part k (BGR).
cv::Scalar PlanPartColour(int part);

// Reads PLAN/plan.json (errors name the file and the field).
SurveyPlan ReadSurveyPlan(const std::string& plan_dir);
void WriteSurveyPlan(const SurveyPlan& plan, const std::string& plan_dir);

// Folders and files inside a plan.
std::string PlanPartDir(const std::string& plan_dir, int part);
std::string PlanTilePath(const std::string& plan_dir, int tile);       // tiles/T.tif
std::string PlanTileEmptyPath(const std::string& plan_dir, int tile);  // tiles/T.empty

// Slurm job scripts for a plan (PLAN/slurm/): a job array over the parts, a
// balance job, a job array over tile groups, a finish job, chained with
// --dependency=afterok by submit.sh. Requests are per task.
struct SlurmScriptOptions {
  std::string evortho_path;  // absolute path of the evortho binary
  std::string output_path;   // mosaic written by the finish job
  int part_cpus = 2;
  int part_mem_mb = 4096;
  int part_time_min = 120;
  int tile_mem_mb = 1024;
  int tile_time_min = 20;
  int tiles_per_task = 16;  // tiles merged by one array task
  std::string partition;    // empty = the cluster default
  bool Check(std::string* error) const;
};
struct SlurmScriptSummary {
  std::string dir;
  std::vector<std::string> files;
  int part_tasks = 0;
  int tile_tasks = 0;
};
SlurmScriptSummary WriteSlurmScripts(const SlurmScriptOptions& options,
                                     const std::string& plan_dir);

}  // namespace evortho
