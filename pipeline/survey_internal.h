// Shared by the merge steps of a split-merge survey (survey_merge.cc,
// survey_finish.cc): the built parts as the merge sees them.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/geotiff.h"
#include "pipeline/survey_plan.h"

namespace evortho::survey_internal {

struct BuiltPart {
  int index = 0;
  std::string mosaic_path;
  cv::Rect rect;     // the part's mosaic in plan-grid pixels
  int channels = 0;  // colour channels (alpha not counted)
  std::shared_ptr<GeoRaster> raster;
};

// Every part's mosaic, checked to be 8-bit with alpha and on the plan grid.
// Throws evortho::Error naming the part that is not built (no part.json).
std::vector<BuiltPart> ReadBuiltParts(const SurveyPlan& plan, const std::string& plan_dir);

// Pixels of `window` (plan-grid pixels) of a part, BGR(A) with alpha last;
// zero (no data) outside the part's mosaic.
cv::Mat ReadPartWindow(const BuiltPart& part, const cv::Rect& window);

}  // namespace evortho::survey_internal
