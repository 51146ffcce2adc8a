// Internals of the orthomosaic shared by its source files and tests: the
// output grid, per-frame geometry, the decoded-frame cache and the per-tile
// renderer. Not a stable interface.
#pragma once

#include <cstdint>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/scene.h"
#include "ortho/exposure.h"
#include "ortho/orthomosaic.h"
#include "ortho/seams.h"
#include "ortho/surface.h"
#include "ortho/view_gsd.h"
#include "ortho/visibility.h"

namespace evortho::ortho_internal {

inline int FloorDiv(int a, int b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// Output grid in UTM: pixel (col, row) centre at
// (x0 + (col + 0.5) res, y0 - (row + 0.5) res).
struct OrthoGrid {
  static constexpr int kNodeStep = 16;  // px between exact ENU nodes
  SiteFrame site;
  double x0 = 0, y0 = 0, res = 1;
  int width = 0, height = 0;
  double h_ref = 0;  // UTM height at which the ENU nodes are computed

  Eigen::Vector2d UtmOfPixel(double col, double row) const;
  Eigen::Vector2d PixelOfUtm(double e, double n) const;
  // ENU x, y and z_ref (ENU up at UTM height h_ref) of every pixel centre of
  // `region` (grid pixel coordinates; may extend beyond the grid). Exact at
  // the global node grid, bilinear in between: the UTM -> ENU map is smooth
  // but not a similarity (grid convergence, scale factor).
  void EnuField(const cv::Rect& region, cv::Mat* x, cv::Mat* y, cv::Mat* z_ref) const;
  // This grid coarsened by `factor` (every factor x factor block of cells is
  // one cell), as the exposure and seam passes use it.
  OrthoGrid Coarsened(int factor) const;
};

// ENU x, y and surface height z of every cell centre of `grid`.
void GroundField(const OrthoGrid& grid, const Surface& surface, cv::Mat* x, cv::Mat* y, cv::Mat* z);

struct FrameInfo {
  int image_index = 0;  // into scene.images
  const Camera* camera = nullptr;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();  // cam_from_world
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // in world
  // DSM occlusion test (not owned; nullptr = none, as for planes):
  // ProjectRegion treats cells hidden from `center` as not seen.
  const DsmOcclusion* occlusion = nullptr;
  // View score weight of -ln(local GSD) and the GSD cap (m): cells where the
  // frame is coarser are not seen (ortho/view_gsd.h). Set by BuildOrthomosaic.
  double gsd_weight = 0;
  double max_gsd_m = std::numeric_limits<double>::infinity();
  std::vector<Eigen::Vector3d> footprint_enu;  // on the main plane
  Eigen::Vector2d utm_min = Eigen::Vector2d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector2d utm_max = Eigen::Vector2d::Constant(-std::numeric_limits<double>::infinity());
  Eigen::Vector2i px_min = Eigen::Vector2i::Zero();  // grid bbox (inclusive)
  Eigen::Vector2i px_max = Eigen::Vector2i::Zero();
  int channels_hint = -1;
  // Exposure gain per channel (B, G, R or gray), applied when sampling.
  cv::Scalar gain = cv::Scalar::all(1.0);
  // Block mode: lattice of gains relative to `gain` (CV_32FC(channels),
  // blocks x blocks, see ApplyBlockGains); empty = none.
  cv::Mat block_gains;

  bool Touches(const cv::Rect& r) const {
    return px_max.x() >= r.x && px_min.x() < r.x + r.width && px_max.y() >= r.y &&
           px_min.y() < r.y + r.height;
  }
};

// `out_channels` (1 gray or 3 BGR) version of a decoded frame, in its own
// depth (8- or 16-bit: the mosaic keeps the input's bit depth).
cv::Mat ConvertForMosaic(const cv::Mat& raw, int out_channels, const std::string& path);

// Factor that turns sample values of `depth` (CV_8U or CV_16U) into 8-bit
// levels (1 or 1/257), the unit of the exposure noise and the seam costs.
inline double LevelsPerSampleValue(int depth) { return depth == CV_16U ? 1.0 / 257.0 : 1.0; }

// LRU cache of decoded frames with a memory budget; thread-safe. Every
// frame must have `out_depth` (CV_8U or CV_16U, MosaicDepth); a frame of
// another depth is an evortho::Error naming it.
class ImageCache {
 public:
  ImageCache(const Scene& scene, const std::vector<FrameInfo>& frames, int out_channels,
             int64_t budget_bytes, int out_depth = CV_8U);
  std::shared_ptr<const cv::Mat> Get(int frame);
  int64_t reads() const;
  int depth() const { return out_depth_; }

 private:
  struct Entry {
    std::shared_ptr<const cv::Mat> image;
    int64_t last_use = 0;
    int64_t bytes = 0;
  };
  const Scene& scene_;
  const std::vector<FrameInfo>& frames_;
  int out_channels_;
  int64_t budget_bytes_;
  int out_depth_;
  mutable std::mutex mutex_;
  std::map<int, Entry> entries_;
  int64_t used_bytes_ = 0;
  int64_t clock_ = 0;
  int64_t reads_ = 0;
};

// Footprint polygon (ENU) of an image border on the plane z = plane_up_m;
// rays near or above the horizon are clipped at max_range_factor x height.
std::vector<Eigen::Vector3d> FootprintOnPlane(const Camera& cam, const Rigid3d& cam_from_world,
                                              double plane_up_m, double max_range_factor);

// Projects world points (x, y, z per pixel) into frame `f`: image coordinates
// (-1 where not seen at least border_px inside the image, hidden, or coarser
// than f.max_gsd_m) and the view score (higher is better; -1e30 where not
// seen). With `gsd_m`: the local GSD (m, CV_32F) wherever the point falls in
// the image, also where the cap removed it; 0 elsewhere.
void ProjectRegion(const FrameInfo& f, const cv::Mat& x, const cv::Mat& y, const cv::Mat& z,
                   int border_px, cv::Mat* map_x, cv::Mat* map_y, cv::Mat* score,
                   cv::Mat* gsd_m = nullptr);

// Local GSD (m) of frame `f` at world point `point`, whose camera
// coordinates are `point_in_cam` (ortho/view_gsd.h).
double LocalGsd(const FrameInfo& f, const Eigen::Vector3d& point_in_cam);

// Overlap statistics of every frame pair on a coarse copy of the grid
// (at most options.max_cells cells), for the exposure solver. With `bins`,
// also the block-mode bins (options.blocks_per_side) of the pairs used.
std::vector<OverlapStats> CollectOverlaps(const OrthoGrid& grid, const Surface& surface,
                                          const std::vector<FrameInfo>& frames, const Scene& scene,
                                          int out_channels, const ExposureOptions& options,
                                          int num_threads,
                                          std::vector<BlockOverlapStats>* bins = nullptr);

// Steps of BuildOrthomosaic, one file each.

// Step 1 (ortho/mosaic_frames.cc): every posed image that sees the ground,
// with its footprint and UTM bounds (not yet the grid bounds); the finite
// GSDs (m) into `gsds`, skipped images counted in `summary`. Throws
// evortho::Error when no frame is left.
std::vector<FrameInfo> CollectFrames(const OrthoOptions& options, const Scene& scene,
                                     const Surface& surface, OrthoSummary* summary,
                                     std::vector<double>* gsds);
// Output channels: 3 (BGR) when any frame is in colour, else 1 (gray).
int MosaicChannels(const Scene& scene, const std::vector<FrameInfo>& frames);
// Output sample depth: CV_8U or CV_16U, that of every frame (in-memory
// pixels, else the file header). Throws evortho::Error naming the first
// frame whose depth differs from the first frame's, or that is neither.
int MosaicDepth(const Scene& scene, const std::vector<FrameInfo>& frames);

// Step 2 (ortho/mosaic_grid.cc): the output cell (m), options.resolution_m
// or the median GSD for auto (<= 0); sets summary->median_gsd_m and warns
// when the resolution oversamples the input.
double ChooseResolution(const OrthoOptions& options, std::vector<double> gsds,
                        OrthoSummary* summary);
// Step 3: the grid over the union of the footprints plus the margin,
// snapped to `res`; sets every frame's grid bounds (px_min, px_max).
OrthoGrid MakeOutputGrid(const OrthoOptions& options, const Scene& scene, double plane_up_m,
                         double res, std::vector<FrameInfo>* frames);

// Step 4 (ortho/exposure_overlaps.cc): gains per frame (and per block in
// block mode) from CollectOverlaps, set on the frames; summary->exposure.
void BalanceExposure(const OrthoOptions& options, const OrthoGrid& grid, const Surface& surface,
                     const Scene& scene, int out_channels, int num_threads,
                     std::vector<FrameInfo>* frames, OrthoSummary* summary);

// Seam labels on a coarse copy of the grid (ortho/seams.cc): labels(r, c) =
// frame index (into `frames`) that output cells [c*factor, (c+1)*factor) x
// [r*factor, (r+1)*factor) take where it sees them; -1 = no override (the
// refinement kept the score's choice there, or no frame).
struct CoarseSeamLabels {
  int factor = 1;
  cv::Mat labels;  // CV_32S
};

// Score labels on the coarse grid, refined by RefineSeamLabels when
// options.mode is kGraphCut (frames downscaled, sampled in their corridors).
CoarseSeamLabels ComputeSeamLabels(const OrthoGrid& grid, const Surface& surface,
                                   const std::vector<FrameInfo>& frames, const Scene& scene,
                                   int out_channels, const SeamOptions& options, int num_threads,
                                   SeamSummary* summary);

// Step 6 (ortho/tile_stream.cc): renders every tile in parallel and streams
// it to `output_path` (and options.labels_path), then the preview, the
// footprints and the seamlines; sets the tile, coverage and read counts of
// `summary` (whose geotransform, epsg and bits_per_sample are set: the
// GeoTIFF is Byte or UInt16 after them).
void StreamTiles(const OrthoOptions& options, const Scene& scene, const OrthoGrid& grid,
                 const Surface& surface, const std::vector<FrameInfo>& frames, int out_channels,
                 const CoarseSeamLabels* seams, int num_threads, const std::string& output_path,
                 OrthoSummary* summary);

// Side outputs (ortho/outputs.cc).
// `preview`: colour/gray + alpha, 8- or 16-bit (written as an 8-bit PNG,
// 16-bit stretched by StretchForDisplay over the covered pixels).
void WritePreview(const std::string& path, const cv::Mat& preview);
void WriteFootprintsGeoJson(const std::string& path, const Scene& scene,
                            const std::vector<FrameInfo>& frames, int epsg);
// `labels`: decimated source map (every step-th pixel), image index + 1.
void WriteSeamlinesGeoJson(const std::string& path, const OrthoGrid& grid, const cv::Mat& labels,
                           int step, int epsg);

// ProjectRegion for a smooth (plane) surface: exact at the global node grid
// and bilinear inside cells that the frame sees entirely, exact elsewhere.
// `region` gives the grid position of the arrays.
void ProjectRegionSmooth(const FrameInfo& f, const cv::Rect& region, const cv::Mat& x,
                         const cv::Mat& y, const cv::Mat& z, int border_px, cv::Mat* map_x,
                         cv::Mat* map_y, cv::Mat* score, cv::Mat* gsd_m = nullptr);

// The sharpest view's local GSD on a coarse copy of the grid (frames
// uncapped): the area seen and the area a cap removes.
struct ViewGsdField {
  int factor = 1;   // output px per coarse cell
  cv::Mat min_gsd;  // CV_32F, m; 0 where no frame sees the cell
};
ViewGsdField MeasureViewGsd(const OrthoGrid& grid, const Surface& surface,
                            const std::vector<FrameInfo>& frames, int max_cells, int num_threads);
// Local GSD (m) of frame `f` at its image centre on z = plane_up_m; NaN
// when the centre ray misses the plane.
double FrameCentreGsd(const FrameInfo& f, double plane_up_m);
// Reference GSD (median of FrameCentreGsd), cap and the areas seen and
// removed on the field; `summary` gets them.
void SummarizeViewGsd(const ViewGsdOptions& options, const OrthoGrid& grid,
                      const std::vector<FrameInfo>& frames, double plane_up_m,
                      const ViewGsdField& field, ViewGsdSummary* summary);
// Step 3b (ortho/view_gsd.cc): GSD weight and cap set on the frames
// (summary->view_gsd); with options.view_gsd.crop_to_cap the grid shrinks to
// the cells left and frames outside it are dropped.
void SelectViewsByGsd(const OrthoOptions& options, const Scene& scene, const Surface& surface,
                      int num_threads, OrthoGrid* grid, std::vector<FrameInfo>* frames,
                      OrthoSummary* summary);

// Renders output tiles: geometry, view selection, sampling, blending.
class TileRenderer {
 public:
  TileRenderer(const OrthoGrid& grid, const Surface& surface, const std::vector<FrameInfo>& frames,
               ImageCache& cache, const OrthoOptions& options, int out_channels);
  // The tile in the cache's depth (colour/gray + alpha; alpha 255 or 65535
  // where covered) and its number of covered pixels; optionally the source
  // of every pixel (frame index + 1, 0 = none) and the number of covered
  // pixels whose source view is coarser than the SetCoarseGsd threshold.
  cv::Mat Render(const cv::Rect& tile, int64_t* covered, cv::Mat* labels = nullptr,
                 int64_t* coarse_source = nullptr) const;
  // Local GSD (m) above which a source view counts as coarse (0 = none).
  void SetCoarseGsd(double gsd_m) { coarse_gsd_m_ = gsd_m; }
  // Margin (px) computed around a tile so that blending near its border is
  // the same as on the whole canvas.
  int margin() const { return margin_; }
  // Global coarse seam labels (not owned; nullptr = score labels only). A
  // cell takes the frame of its coarse label when that frame sees it, else
  // the best-scoring frame.
  void SetSeamLabels(const CoarseSeamLabels* seams) { seams_ = seams; }

 private:
  // The ground point of every cell of a region: ENU x, y and the surface
  // height z (CV_64F), and the image border the interpolation needs.
  struct RegionPoints {
    cv::Rect region;
    cv::Mat x, y, z;
    int border = 0;
  };
  // A candidate that sees part of the region. Only a 1-byte mask is kept
  // (a tile can have 100+ candidates); the maps are recomputed for the
  // frames that end up labelled.
  struct View {
    int frame;
    cv::Mat seen;  // CV_8U, 255 where the frame sees the cell (map_x >= 0)
  };
  RegionPoints SurfacePoints(const cv::Rect& region) const;
  // Image coordinates and view scores of the region's points in frame `fi`.
  void Project(int fi, const RegionPoints& points, cv::Mat* map_x, cv::Mat* map_y, cv::Mat* score,
               cv::Mat* gsd_m = nullptr) const;
  // The candidates plus the frames of the coarse seam labels over the
  // region that touch it, in frame order.
  std::vector<int> AddSeamFrames(std::vector<int> candidates, const cv::Rect& region) const;
  // label(r, c) = index into the returned views of the best-scoring frame
  // (-1 = none; ties keep the earlier frame).
  std::vector<View> LabelByScore(const std::vector<int>& candidates, const RegionPoints& points,
                                 cv::Mat* label) const;
  // The coarse seam label's frame wherever it sees the cell.
  void ApplySeamLabels(const cv::Rect& region, const std::vector<View>& views,
                       cv::Mat* label) const;
  // The labelled frames sampled (gains applied) and blended: CV_32FC(n);
  // moving objects (ortho/movers.h) relabelled in `label` and not blended.
  // With `source_gsd`: the local GSD (m) of every cell's labelled view.
  cv::Mat SampleAndBlend(const RegionPoints& points, const std::vector<View>& views,
                         cv::Mat* label, cv::Mat* source_gsd = nullptr) const;
  // Candidates that can win at least one cell of the region.
  std::vector<int> PruneCandidates(const std::vector<int>& candidates, const cv::Rect& region,
                                   const cv::Mat& x, const cv::Mat& y, const cv::Mat& z,
                                   int border) const;

  const OrthoGrid& grid_;
  const Surface& surface_;
  const std::vector<FrameInfo>& frames_;
  ImageCache& cache_;
  const OrthoOptions& options_;
  int out_channels_;
  int margin_ = 0;
  const CoarseSeamLabels* seams_ = nullptr;
  double coarse_gsd_m_ = 0;
};

}  // namespace evortho::ortho_internal
