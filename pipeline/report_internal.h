// The named steps of WriteBuildReport (pipeline/report.cc), one file each,
// shared by them and their tests. Not a stable interface (not installed).
#pragma once

#include <cmath>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/scene.h"
#include "pipeline/build.h"
#include "pipeline/report.h"

namespace evortho::report_internal {

// One line of the checks table.
struct Check {
  std::string name;
  std::string value;
  Quality quality;
  std::string rule;
};

// Green at `green` or better, orange at `orange` or better, else red (and
// red when v is not finite).
Quality Grade(double v, double green, double orange, bool higher_is_better);
// Fixed-point text with `digits` decimals.
std::string Fmt(double v, int digits = 2);

// The figures the checks, the JSON and the Markdown share.
struct ReportFigures {
  int registered = 0;         // by SfM or given poses (0 in direct mode)
  double registered_pct = 0;  // of the images in
  // Camera centres against their GNSS priors: squared horizontal and
  // vertical residuals (m^2) per image with both, their RMS and the
  // largest horizontal residual (m).
  std::vector<double> res_h, res_v;
  double rms_h = 0, rms_v = 0, max_h = 0;
  double covered_m2 = 0;                 // mosaic pixels with data x cell area
  double median_overlap = std::nan("");  // frames per covered cell
  std::string overlap_png, cameras_png;  // picture paths
};

// Everything but median_overlap (pipeline/report_checks.cc).
ReportFigures ComputeReportFigures(const BuildSummary& s, const Scene& scene,
                                   const std::string& mosaic_path);
// The checks table (Pix4D-style thresholds, scaled to this pipeline).
std::vector<Check> QualityChecks(const BuildSummary& s, const ReportFigures& figures);

// The overlap map and the cameras over a preview of the mosaic
// (pipeline/report_pictures.cc); returns the median overlap (NaN when the
// mosaic is empty).
double WriteReportPictures(const BuildSummary& s, const Scene& scene,
                           const std::string& mosaic_path, const ReportFigures& figures);

// <mosaic>.report.json (pipeline/report_json.cc).
nlohmann::json ReportJson(const BuildSummary& s, const Scene& scene, const std::string& mosaic_path,
                          const ReportFigures& figures, const std::vector<Check>& checks);
// <mosaic>.report.md (pipeline/report_markdown.cc).
std::string ReportMarkdown(const BuildSummary& s, const Scene& scene,
                           const std::string& mosaic_path, const ReportFigures& figures,
                           const std::vector<Check>& checks);

}  // namespace evortho::report_internal
