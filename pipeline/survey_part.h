// Split-merge surveys, step 2: one part. The build pipeline (pipeline/build.h:
// direct georeferencing, SfM with the GNSS priors, ortho) runs on the part's
// images only and renders onto the plan's grid (ortho ImposedGrid): the same
// CRS, cell size and pixel alignment as every other part, clipped to the
// whole tiles its footprints touch. Memory depends on the part alone: the
// folder's listing and GNSS are read for all images, pixels only for the
// part's.
//
// Writes PLAN/parts/K/: mosaic.tif (+ .report.json/.md), poses.csv (file,
// easting, northing, up, quaternion in the plan's UTM), work/ (caches, the
// SfM model and sparse points), part.json (what the merge reads).
#pragma once

#include <string>

#include "pipeline/build.h"

namespace evortho {

struct SurveyPartOptions {
  // The build's options; the input, resolution, tile size and grid come
  // from the plan and replace these fields.
  BuildOptions build;
  bool Check(std::string* error) const;
};

struct SurveyPartSummary {
  int part = 0;
  int num_images = 0;
  BuildSummary build;
  std::string mosaic_path;
  std::string poses_path;
  std::string part_json_path;
  std::string BriefReport() const;
};

// Builds part `part` of the plan in `plan_dir`. Throws evortho::Error for a
// missing plan, a part index out of range, images of the list missing from
// the folder.
SurveyPartSummary BuildSurveyPart(const SurveyPartOptions& options, const std::string& plan_dir,
                                  int part);

}  // namespace evortho
