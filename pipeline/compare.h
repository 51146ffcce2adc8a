// `evortho compare PREP --reference REF`: builds every frames folder of a
// `prepare` output (rgb, events, fused_<method>) with the same settings,
// evaluates each against the reference (eval/evaluation.h) and writes the
// seeds' table (EvMAPPER, Cladera et al.: Sequence, Type, PSNR Color [dB],
// PSNR Gray [dB], SSIM, Non-zero pixels [M]; best per column in bold,
// failures listed as failures; plus the absolute median shift and the scale
// of the reference -> mosaic similarity, so a mosaic at the wrong scale shows) as Markdown, CSV and
// JSON, plus one figure: the registered mosaics side by side at the reference scale with a zoomed
// detail crop.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "eval/evaluation.h"
#include "pipeline/build.h"

namespace evortho {

struct CompareOptions {
  // Settings used for every build (only the frames folder changes).
  BuildOptions build;
  // Evaluation settings (registration defaults to geo for GeoTIFFs).
  EvalOptions eval;
  // Frames folders to build by name ("rgb", "events", "fused_mean", ...);
  // empty = every frames folder found in PREP.
  std::vector<std::string> types;
  // Name in the "Sequence" column; empty = the PREP folder's name (or its
  // parent's when that is "prep").
  std::string sequence_name;
  // Detail crop in reference pixels; empty = the most textured square of
  // side detail_px inside the area the mosaics cover.
  cv::Rect detail;
  int detail_px = 200;
  // Longest side of each mosaic panel in the figure (px).
  int figure_panel_px = 480;

  bool Check(std::string* error) const;
};

struct CompareRow {
  std::string folder;  // frames folder name ("rgb", "fused_mean")
  std::string type;    // table label ("RGB", "Events", "Fused mean")
  std::string mosaic_path;
  bool built = false;
  bool ok = false;            // built and registered
  std::string failure;        // why not
  int frames = 0;             // frames loaded from the folder
  int frames_registered = 0;  // frames with a pose in the build
  int frames_used = 0;        // frames that contributed to the mosaic
  double build_seconds = 0;
  EvalSummary eval;
};

struct CompareSummary {
  std::string sequence;
  std::vector<CompareRow> rows;
  std::string markdown_path, csv_path, json_path, figure_path;
  std::string table_markdown;  // the table as written
  cv::Rect detail;             // detail crop used (reference px)
  double seconds = 0;
};

// Frames folders of a prepare output, in table order: rgb, events, then
// fused_* by name (folders holding a frames.csv or images).
std::vector<std::string> ListFramesFolders(const std::string& prep_dir);

// Table label of a frames folder name: rgb -> RGB, events -> Events,
// fused_esri -> "Fused esri".
std::string TypeLabel(const std::string& folder);

// Runs the comparison; writes OUT/<folder>.tif (mosaics), OUT/eval_<folder>.json,
// OUT/compare.{md,csv,json,png}. A build or registration that fails becomes
// a failed row. Throws evortho::Error for bad inputs (missing PREP or
// reference, no frames folders).
CompareSummary Compare(const CompareOptions& options, const std::string& prep_dir,
                       const std::string& reference_path, const std::string& out_dir);

// The seeds' table as Markdown (best per column bold, failures as "failed").
std::string CompareTableMarkdown(const CompareSummary& summary);

}  // namespace evortho
