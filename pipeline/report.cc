#include "pipeline/report.h"

#include "core/logging.h"
#include "io/image_io.h"
#include "pipeline/build.h"
#include "pipeline/report_internal.h"

namespace evortho {

std::string QualityName(Quality q) {
  switch (q) {
    case Quality::kGreen:
      return "green";
    case Quality::kOrange:
      return "orange";
    case Quality::kRed:
      return "red";
  }
  return "red";
}

// Steps: figures -> pictures (median overlap) -> checks -> JSON and Markdown.
void WriteBuildReport(const BuildSummary& s, const Scene& scene, const std::string& mosaic_path,
                      std::string* json_path_out, std::string* md_path_out) {
  const std::string json_path = mosaic_path + ".report.json";
  const std::string md_path = mosaic_path + ".report.md";
  using namespace report_internal;
  ReportFigures figures = ComputeReportFigures(s, scene, mosaic_path);
  figures.median_overlap = WriteReportPictures(s, scene, mosaic_path, figures);
  const std::vector<Check> checks = QualityChecks(s, figures);
  const nlohmann::json j = ReportJson(s, scene, mosaic_path, figures, checks);
  const std::string md = ReportMarkdown(s, scene, mosaic_path, figures, checks);

  WriteTextFileAtomic(json_path, j.dump(2) + "\n");
  WriteTextFileAtomic(md_path, md);
  LogInfo("report", "quality report: " + md_path);
  if (json_path_out) *json_path_out = json_path;
  if (md_path_out) *md_path_out = md_path;
}

}  // namespace evortho
