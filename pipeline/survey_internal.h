// Shared by the merge steps of a split-merge survey (survey_merge.cc,
// survey_finish.cc): the built parts as the merge sees them.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/geotiff.h"
#include "pipeline/survey_align.h"
#include "pipeline/survey_plan.h"

namespace evortho::survey_internal {

struct BuiltPart {
  int index = 0;
  std::string mosaic_path;
  cv::Rect rect;         // the part's mosaic in plan-grid pixels (its own frame)
  cv::Rect common_rect;  // where it lands after the alignment (plan-grid pixels)
  int channels = 0;      // colour channels (alpha not counted)
  std::shared_ptr<GeoRaster> raster;
  // Part frame -> common frame; resampled through only when `resample`.
  PartTransform to_common;
  bool resample = false;
  // Plan-grid pixel (col, row) in the common frame -> the part raster's
  // pixel (x, y), as a 2x3 affine (used when `resample`).
  cv::Matx23d common_to_raster_px;
};

// The built parts from their part.json (extent) and PLAN/part_align.json
// (solved when missing or stale); the mosaics of the parts whose aligned
// extent meets `window` are opened and checked to be 8-bit with alpha on the
// plan grid (every part when `window` is empty), the others left out.
// Throws evortho::Error naming the part that is not built (no part.json).
std::vector<BuiltPart> ReadBuiltParts(const SurveyPlan& plan, const std::string& plan_dir,
                                      const cv::Rect& window = cv::Rect());

// Pixels of `window` (plan-grid pixels, common frame) of a part, BGR(A) with
// alpha last; zero (no data) outside the part's mosaic. Resampled bilinearly
// (premultiplied by alpha) when the part's alignment moves it.
cv::Mat ReadPartWindow(const BuiltPart& part, const cv::Rect& window);

}  // namespace evortho::survey_internal
