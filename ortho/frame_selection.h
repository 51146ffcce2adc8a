// Which posed frames go into the mosaic (the `build` step before the
// orthomosaic). Frames lower than --min-agl above the ground (take-off and
// landing) are left out: their footprints are small, their GSD unlike the
// rest, and in direct mode their height is the least certain. With direct
// poses, frames in a fast climb or descent (DirectFrame::vertical_motion)
// are left out too: their GNSS altitude lags and their image motion is zoom.
// Left-out frames keep their poses (and helped the adjustment).
#pragma once

#include <string>
#include <vector>

#include "core/scene.h"
#include "ortho/surface.h"
#include "sfm/direct_georeferencing.h"

namespace evortho {

struct FrameSelectionOptions {
  // Frames lower than this above the ground are left out of the mosaic (m;
  // 0 keeps all). prepare's altitude filter uses the same 20 m.
  double min_agl_m = 20;
  // With direct poses, also leave out frames in a fast climb or descent.
  bool skip_vertical_motion = true;

  bool Check(std::string* error) const;
};

// What the heights above the ground were measured against.
enum class SelectionGround {
  kDirect,    // direct georeferencing's ground (DirectGeorefSummary)
  kSfmPlane,  // the ground plane fitted to the SfM points (or its fallback)
};
const char* SelectionGroundName(SelectionGround ground);  // "direct ground", "SfM ground plane"

struct FrameSelectionSummary {
  bool applied = false;  // false: every frame offered (e.g. given poses)
  SelectionGround ground = SelectionGround::kDirect;
  int frames_posed = 0;       // posed frames offered
  int below_min_agl = 0;      // left out: lower than min_agl_m
  int vertical_motion = 0;    // left out: climbing or descending (direct poses only)
  double median_agl_m = 0;    // over the posed frames
  std::vector<int> left_out;  // indices into Scene::images, ascending

  std::string BriefReport() const;
};

// Direct poses: the heights and vertical motion found by DirectGeoreference
// (`direct.frames` index-aligned with scene.images).
FrameSelectionSummary SelectFramesDirect(const FrameSelectionOptions& options, const Scene& scene,
                                         const DirectGeorefSummary& direct);

// Poses from structure from motion: heights above the ground plane fitted to
// the sparse points (FitGroundPlane, with its fallbacks).
FrameSelectionSummary SelectFramesOverPoints(const FrameSelectionOptions& options,
                                             const Scene& scene, const PlaneFitOptions& plane_fit);

}  // namespace evortho
