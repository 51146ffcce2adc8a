// Resolution-aware view selection (issue 21 item 1).
//
// The local ground sample distance of a view at an output cell is the
// largest ground distance (m) one input pixel spans there: 1 / the smaller
// singular value of the Jacobian d(u, v) / d(east, north) of the projection
// of the horizontal ground through the camera's pinhole part (distortion
// changes it by a few per cent at the image corners). A nadir view over flat
// ground has the same GSD everywhere; an oblique view stretches its far
// field along the ray, which is what a cell taken from it looks smeared by.
//
// The GSD enters the view score (higher is better), per cell and view:
//   score = -(off-nadir angle + 0.5 * r / half diagonal) - gsd_weight * ln(gsd)
// so that a view twice as coarse loses gsd_weight * 0.69 (0.69 rad = 40 deg
// of off-nadir angle at the default weight 1). A view coarser at a cell than
// max_gsd_ratio x the reference GSD does not see that cell (as if outside its
// image): cells no view sees within the cap stay transparent.
#pragma once

#include <cstdint>
#include <string>

namespace evortho {

struct ViewGsdOptions {
  // Weight of -ln(local GSD) in the view score (0 = the GSD does not enter
  // the choice: most nadir ray, then nearest frame centre, as before).
  double gsd_weight = 1.0;
  // Cells whose sharpest view is coarser than this x the reference GSD (the
  // median over the frames of the local GSD at the image centre, the
  // survey's nominal GSD) are left transparent
  // (0 = no cap). 2.5: the 2x figure stays visible below the cap, and
  // a far field 2.5x coarser than the mosaic is where roads blur into
  // streaks (docs/ortho.md "Resolution-aware view selection").
  double max_gsd_ratio = 2.5;
  // Also crop the output grid to the cells left after the cap.
  bool crop_to_cap = true;
  // Upper bound on the coarse cells of the GSD pass (the areas seen and
  // removed, and the crop, are measured on it).
  int max_cells = 250000;

  bool Check(std::string* error) const;
};

// Source share figure of the report: output area whose source view has a
// local GSD above this multiple of the reference GSD.
constexpr double kCoarseSourceRatio = 2.0;

struct ViewGsdSummary {
  double gsd_weight = 0;
  double max_gsd_ratio = 0;    // 0 = no cap
  double reference_gsd_m = 0;  // median over the frames of the GSD at the image centre
  double cap_gsd_m = 0;        // max_gsd_ratio x reference (0 = no cap)
  double cell_m = 0;           // coarse cell of the GSD pass
  double seen_area_m2 = 0;     // area some view sees (before the cap)
  double removed_area_m2 = 0;  // of which no view is within the cap
  double removed_percent = 0;  // removed / seen x 100
  // Output pixels (exact, from the rendered tiles) whose source view's local
  // GSD exceeds kCoarseSourceRatio x the reference, and their share of the
  // covered pixels.
  int64_t coarse_source_pixels = 0;
  double coarse_source_area_m2 = 0;
  double coarse_source_percent = 0;

  std::string BriefReport() const;
};

}  // namespace evortho
