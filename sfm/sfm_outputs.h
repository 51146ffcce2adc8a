// SfM stage 8: what a run leaves in its work folder: the model as COLMAP
// text (sparse/cameras.txt, images.txt, points3D.txt), the points as
// sparse.ply, the poses as poses.csv (UTM; only with a site) and the
// summary as sfm_summary.json (sfm/model_io.h). Each file is written to a
// temporary name and renamed when complete.
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"

namespace evortho {

// Creates `work_dir`; `features` index like scene.images (for the COLMAP
// keypoints), `summary_json` is SfmSummary::ToJson().
void WriteSfmOutputs(const std::string& work_dir, const Scene& scene,
                     const std::vector<ImageFeatures>& features, const std::string& summary_json);

}  // namespace evortho
