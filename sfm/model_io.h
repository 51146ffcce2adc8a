// Stage 8 of SfM: writing and reading models and poses.
//  - COLMAP text model (cameras.txt, images.txt, points3D.txt), see
//    https://colmap.github.io/format.html. COLMAP puts the centre of the
//    top-left pixel at (0.5, 0.5); evortho at (0, 0): principal points and
//    2D points are shifted by +0.5 on export.
//  - PLY sparse cloud (ASCII, x y z in the local ENU frame, RGB).
//  (Pose CSV files: io/poses_csv.h.)
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "sfm/features.h"

namespace evortho {

// Writes the COLMAP text model into `dir` (created). With `features` (one
// per scene image) every keypoint is listed and POINT2D_IDX are keypoint
// indices; without, only the observed points are listed (projected from
// the 3D points) and tracks are re-indexed to them.
void WriteColmapText(const Scene& scene, const std::vector<ImageFeatures>* features,
                     const std::string& dir);

// Writes the 3D points as an ASCII PLY with colours.
void WritePly(const Scene& scene, const std::string& path);

}  // namespace evortho
