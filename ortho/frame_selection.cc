#include "ortho/frame_selection.h"

#include <cmath>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

constexpr const char* kStage = "select";

// Leaves out frames below the limit (`agl_m` per image, NaN = keep) and those
// flagged in `vertical`; throws when nothing is left.
FrameSelectionSummary Select(const FrameSelectionOptions& options, const Scene& scene,
                             SelectionGround ground, const std::vector<double>& agl_m,
                             const std::vector<char>& vertical) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "frame selection options");
  FrameSelectionSummary s;
  s.applied = true;
  s.ground = ground;
  std::vector<double> posed_agl;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    if (!scene.images[i].HasPose()) continue;
    ++s.frames_posed;
    if (std::isfinite(agl_m[i])) posed_agl.push_back(agl_m[i]);
    if (options.min_agl_m > 0 && agl_m[i] < options.min_agl_m) {
      ++s.below_min_agl;
    } else if (vertical[i]) {
      ++s.vertical_motion;
    } else {
      continue;
    }
    s.left_out.push_back(static_cast<int>(i));
  }
  s.median_agl_m = Median(posed_agl, 0);
  if (s.frames_posed > 0 && static_cast<int>(s.left_out.size()) == s.frames_posed) {
    throw Error(Str() << "every one of the " << s.frames_posed
                      << " posed frames is left out of the mosaic (" << s.BriefReport()
                      << "): lower --min-agl (median height above the ground " << s.median_agl_m
                      << " m) or set it to 0",
                "", "--min-agl");
  }
  LogInfo(kStage, s.BriefReport());
  if (2 * static_cast<int>(s.left_out.size()) > s.frames_posed)
    LogWarning(kStage, Str() << "most frames are left out of the mosaic; lower --min-agl (now "
                             << options.min_agl_m << " m, median height above the ground "
                             << s.median_agl_m << " m) to keep more");
  return s;
}

}  // namespace

bool FrameSelectionOptions::Check(std::string* error) const {
  if (!(min_agl_m >= 0) || !std::isfinite(min_agl_m)) {
    *error = "min_agl_m (--min-agl) must be a finite number >= 0";
    return false;
  }
  return true;
}

const char* SelectionGroundName(SelectionGround ground) {
  switch (ground) {
    case SelectionGround::kDirect:
      return "direct ground";
    case SelectionGround::kSfmPlane:
      return "SfM ground plane";
  }
  return "?";
}

std::string FrameSelectionSummary::BriefReport() const {
  if (!applied) return "all posed frames offered to the mosaic";
  return Str() << frames_posed - static_cast<int>(left_out.size()) << " of " << frames_posed
               << " posed frames for the mosaic: " << below_min_agl << " below --min-agl, "
               << vertical_motion << " climbing or descending left out (heights over the "
               << SelectionGroundName(ground) << ", median " << median_agl_m << " m)";
}

FrameSelectionSummary SelectFramesDirect(const FrameSelectionOptions& options, const Scene& scene,
                                         const DirectGeorefSummary& direct) {
  if (direct.frames.size() != scene.images.size())
    throw Error("direct georeferencing summary does not match the scene's images");
  std::vector<double> agl(scene.images.size());
  std::vector<char> vertical(scene.images.size(), 0);
  for (size_t i = 0; i < scene.images.size(); ++i) {
    agl[i] = direct.frames[i].agl_m;
    vertical[i] = options.skip_vertical_motion && direct.frames[i].vertical_motion;
  }
  return Select(options, scene, SelectionGround::kDirect, agl, vertical);
}

FrameSelectionSummary SelectFramesOverPoints(const FrameSelectionOptions& options,
                                             const Scene& scene, const PlaneFitOptions& plane_fit) {
  const PlaneFitSummary fit = FitGroundPlane(plane_fit, scene);
  std::vector<double> agl(scene.images.size(), std::nan(""));
  for (size_t i = 0; i < scene.images.size(); ++i) {
    if (!scene.images[i].HasPose()) continue;
    const Eigen::Vector3d c = CenterInWorld(scene.images[i].cam_from_world);
    agl[i] = c.z() - (fit.plane[0] + fit.plane[1] * c.x() + fit.plane[2] * c.y());
  }
  return Select(options, scene, SelectionGround::kSfmPlane, agl,
                std::vector<char>(scene.images.size(), 0));
}

}  // namespace evortho
