#include "pipeline/prepare_outputs.h"

#include <filesystem>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace fs = std::filesystem;

CreatedFolders::~CreatedFolders() {
  if (keep_) return;
  // Outermost first: removing it removes the inner ones too.
  for (const std::string& dir : created_) {
    std::error_code ec;
    if (fs::exists(dir, ec)) fs::remove_all(dir, ec);
  }
}

void CreatedFolders::Create(const std::string& dir) {
  std::vector<fs::path> missing;
  std::error_code ec;
  for (fs::path p = fs::absolute(dir).lexically_normal(); !p.empty() && !fs::exists(p, ec);
       p = p.parent_path()) {
    missing.push_back(p);
    if (p == p.parent_path()) break;
  }
  fs::create_directories(dir, ec);
  if (ec) throw Error("cannot create output folder: " + ec.message(), dir);
  if (!missing.empty()) created_.push_back(missing.back().string());
}

void ReportEventDefects(const EventDefects& defects, const EventGeometry& geometry,
                        int64_t outside_calibration, const EventGeometry& calibrated, bool strict,
                        const std::string& source) {
  std::string what = defects.Describe(geometry);
  if (outside_calibration > 0)
    what += (what.empty() ? "" : "; ") + std::to_string(outside_calibration) +
            " events (counted per frame window) outside the calibrated " +
            std::to_string(calibrated.width) + "x" + std::to_string(calibrated.height) +
            " event camera";
  if (what.empty()) return;
  if (strict) throw Error(what + " (refused under --strict)", source, "x, y, p");
  LogWarning("prepare", source + ": " + what + ", dropped (--strict refuses such a recording)");
}

}  // namespace evortho
