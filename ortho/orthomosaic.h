// Orthomosaic: backward mapping of every output cell through the ground
// surface into the frames that see it, tile by tile, streamed into a tiled
// GeoTIFF in the UTM zone of the site (never a whole-canvas buffer).
//
// Per output tile (plus a margin for blending):
//   cell (UTM E, N) -> ENU (exact at a global 16 px node grid, bilinear in
//   between) -> height from the surface -> frames whose precomputed footprint
//   touches the tile -> cam_from_world + full camera model with distortion ->
//   bilinear/bicubic sample. Only frames touching a tile are read (LRU cache).
// View selection: the most nadir ray, then the nearest frame centre, then the
// sharpest view (local GSD, ortho/view_gsd.h), capped; seams
// refined on a coarse copy of the grid to avoid edges (ortho/seams.h).
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/scene.h"
#include "io/geotiff.h"
#include "ortho/blend.h"
#include "ortho/dsm.h"
#include "ortho/exposure.h"
#include "ortho/movers.h"
#include "ortho/seams.h"
#include "ortho/surface.h"
#include "ortho/view_gsd.h"
#include "ortho/visibility.h"

namespace evortho {

enum class OrthoInterpolation { kBilinear, kBicubic };

// An output grid fixed from outside (split-merge surveys, pipeline/survey_plan.h):
// the mosaic is the part of this grid the footprints cover, snapped out to
// whole tiles of it (OrthoOptions::tile_size) and clipped to it, so that the
// tiles of several builds land on the same cells.
struct ImposedGrid {
  int epsg = 0;             // must be the UTM zone of the scene's site
  double x0_m = 0;          // UTM easting of the grid's left edge
  double y0_m = 0;          // UTM northing of its top edge
  double resolution_m = 0;  // cell size; replaces OrthoOptions::resolution_m
  int width_px = 0;         // grid size in cells
  int height_px = 0;
  bool valid() const { return resolution_m > 0 && width_px > 0 && height_px > 0; }
};

enum class SurfaceKind { kPlane, kDsm };

struct OrthoOptions {
  // Output cell size (m). <= 0 means "auto": the median ground sample
  // distance of the frames.
  double resolution_m = 0.01;
  // Warn when the resolution is finer than the median GSD by this factor.
  double oversampling_warn_factor = 2.0;
  // Output tile size (px); also the GeoTIFF block size.
  int tile_size = 512;
  OrthoInterpolation interpolation = OrthoInterpolation::kBilinear;
  // kPlane: ground plane fit (robust) to scene.points, else
  // scene.ground_up_m. kDsm: the DSM file `dsm_path` (any CRS) when given,
  // else a DSM gridded from scene.points; the plane fills where it has no data.
  SurfaceKind surface = SurfaceKind::kPlane;
  PlaneFitOptions plane_fit;
  std::string dsm_path;
  DsmOptions dsm;
  // Occlusion test on DSM surfaces: a frame is not used for the cells a
  // building hides from it (true orthophoto). Not used for planes.
  VisibilityOptions visibility;
  // Writes the surface used (Float32 GeoTIFF, UTM) when not empty.
  std::string write_dsm_path;
  // Resolution-aware view selection: the local GSD in the view score and
  // the cap beyond which cells stay transparent (ortho/view_gsd.h).
  ViewGsdOptions view_gsd;
  // Seam blending (multiband by default).
  BlendOptions blend;
  // Moving objects: pixels where the frames disagree are taken from one
  // agreeing frame and not blended (ortho/movers.h); disabled, the seams'
  // mover_cost is not charged either.
  MoverOptions movers;
  // Per-frame, per-channel gains from the overlaps.
  ExposureOptions exposure;
  // Seamlines: refined on a coarse copy of the grid by a graph cut through
  // low-contrast areas (default), or the view score's boundaries.
  SeamOptions seams;
  // Optional outputs (empty = not written): the source frame of every pixel
  // as a UInt16 GeoTIFF (frame index in scene.images + 1, 0 = none),
  // footprints and seamlines as GeoJSON (EPSG of the mosaic), and a small
  // PNG preview of at most preview_max_px on its long side.
  std::string labels_path;
  std::string footprints_geojson_path;
  std::string seamlines_geojson_path;
  std::string preview_path;
  int preview_max_px = 1024;
  // Memory budget of the decoded-frame cache (MB): ten 12 MP RGB frames, so
  // that 12 MP surveys build within 1 GB (docs/ortho.md); smaller frames are
  // all held (170 of 1000x750).
  int cache_mb = 384;
  // Largest ground distance of a footprint corner from the nadir point, as a
  // multiple of the flying height (clips near-horizon rays).
  double max_footprint_range_factor = 4.0;
  // Extra ground margin around the footprints' union (m).
  double extent_margin_m = 0.0;
  // Output grid imposed from outside (not valid() = from the footprints).
  ImposedGrid imposed_grid;
  // GeoTIFF layout (tile size is taken from tile_size; alpha always on).
  GeoTiffWriterOptions geotiff;
  // Worker threads (0 = OpenMP default).
  int num_threads = 0;

  bool Check(std::string* error) const;
};

struct OrthoSummary {
  std::string output_path;
  int epsg = 0;
  GeoTransform geotransform{0, 1, 0, 0, 0, 1};
  int width = 0;
  int height = 0;
  int bands = 0;  // 4 (RGBA) or 2 (gray + alpha)
  // Bits per sample of every band: 8 (Byte) or 16 (UInt16), that of the
  // input frames; alpha is 255 or 65535 where covered.
  int bits_per_sample = 8;
  double resolution_m = 0;
  double median_gsd_m = 0;
  int num_frames_used = 0;     // frames with a pose and a footprint
  int num_frames_skipped = 0;  // no pose / camera / footprint
  int num_tiles = 0;
  int num_empty_tiles = 0;
  int64_t covered_pixels = 0;  // alpha > 0
  int64_t frame_reads = 0;     // image decodes (cache misses)
  ExposureSummary exposure;    // gains (empty when disabled)
  SeamSummary seams;           // seam refinement (mode "score" = none)
  ViewGsdSummary view_gsd;     // GSD-aware selection: reference, cap, areas
  std::string surface;         // "plane z = ..." / "dsm ..."
  // The fitted ground plane z = a + b x + c y (local ENU of the scene's
  // site, m); a DSM's fallback height is a.
  Eigen::Vector3d ground_plane =
      Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  int64_t occlusion_rays = 0;  // DSM occlusion tests (0 for planes)
  int64_t occluded_rays = 0;   // of which the cell was hidden from the frame
  double seconds = 0;
  int64_t peak_rss_bytes = 0;

  std::string BriefReport() const;
};

// Builds the orthomosaic of `scene` into the GeoTIFF `output_path` (written
// to a temporary name, renamed when complete). Throws evortho::Error on bad
// options or data (no posed frames, unreadable images, ...).
OrthoSummary BuildOrthomosaic(const OrthoOptions& options, const Scene& scene,
                              const std::string& output_path);

// Same with an explicit surface (plane or DSM).
OrthoSummary BuildOrthomosaic(const OrthoOptions& options, const Scene& scene,
                              const Surface& surface, const std::string& output_path);

// Ground sample distance (m/px) of an image at its principal point on a
// horizontal plane z = ground_up_m; NaN when the camera does not see it.
double GroundSampleDistance(const Camera& camera, const Rigid3d& cam_from_world,
                            double ground_up_m);

}  // namespace evortho
