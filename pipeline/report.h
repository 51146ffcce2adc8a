// Quality report of a build, in the style of Pix4D's quality check:
// <mosaic>.report.json (machines) and <mosaic>.report.md (people) with an
// overlap map and the camera positions over a preview of the mosaic.
#pragma once

#include <string>

#include "core/scene.h"

namespace evortho {

struct BuildSummary;

// Traffic light of one check.
enum class Quality { kGreen, kOrange, kRed };
std::string QualityName(Quality q);

// Writes the report files beside `mosaic_path`; returns their paths.
void WriteBuildReport(const BuildSummary& summary, const Scene& scene,
                      const std::string& mosaic_path, std::string* json_path, std::string* md_path);

}  // namespace evortho
