// The compare settings and printout `evortho compare` and `evortho demo`
// share (defined in tools/cmd_compare.cc).
#pragma once

#include <string>

#include "pipeline/compare.h"

namespace evortho::tools {

// CompareOptions with the build mode ("sfm" or "direct") and the mosaic
// resolution (m/px; 0 = median GSD) the CLI gives.
CompareOptions MakeCompareOptions(const std::string& mode, double resolution_m);
// The table, the paths of the written files and the mosaics, on stdout.
void PrintCompareSummary(const CompareSummary& s);

}  // namespace evortho::tools
