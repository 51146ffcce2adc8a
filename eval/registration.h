// Registration of a mosaic onto a reference raster, three ways:
//  - points: >= 5 clicked point pairs, normalised DLT homography by linear
//    least squares (Hartley & Zisserman, "Multiple View Geometry", 2nd ed.,
//    algorithm 4.2: Hartley normalisation, SVD), with a residual per point;
//  - auto: SIFT (Lowe, IJCV 2004) + ratio test + RANSAC homography (Fischler &
//    Bolles 1981) on downsampled copies, refined with full-resolution matches
//    guided by the coarse homography;
//  - geo: through the georeferencing of both rasters (any CRS; GDAL/OGR
//    transforms on a coarse grid, bilinearly interpolated), no homography.
// The result is a per-pixel map: for every reference pixel, the mosaic pixel
// that lands on it. Pixel coordinates here are OpenCV's: (0, 0) is the centre
// of the top-left pixel (GDAL's corner convention shifted by 0.5).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "io/geotiff.h"

namespace evortho {

// An 8-bit raster for evaluation with its validity mask and georeferencing.
struct EvalRaster {
  std::string path;
  cv::Mat image;                                // CV_8UC1 gray or CV_8UC3 BGR
  cv::Mat valid;                                // CV_8UC1, 255 = valid (alpha > 0 / not nodata)
  bool georeferenced = false;                   // has a geotransform and a CRS
  GeoTransform geotransform{0, 1, 0, 0, 0, 1};  // of `image` (after decimation)
  std::string crs_wkt;
  int decimation = 1;  // image = file pixels averaged in decimation^2 blocks
  // File sample values that became 0 and 255 (linear, clamped): 0..255 for
  // 8-bit, the 16-bit range asked for (0..65535 = 1/257 by default).
  double value_lo = 0, value_hi = 255;
  int bits_per_sample = 8;  // of the file (16 for UInt16)
};

// Sample values [lo, hi] of a 16-bit raster mapped onto 0..255.
struct ValueRange16 {
  double lo = 0, hi = 65535;
};

// Reads a raster (any GDAL format) as 8-bit gray/BGR: 16-bit is mapped
// linearly from `range16` (default 0..65535, i.e. 1/257) onto 0..255,
// clamped; alpha and nodata become `valid`. `window` (file pixels, empty =
// all) and `decimation` (>= 1, area average) bound memory on large mosaics.
// Throws evortho::Error naming the file.
EvalRaster ReadEvalRaster(const std::string& path, cv::Rect window = {}, int decimation = 1,
                          const ValueRange16& range16 = ValueRange16());

// Smallest and largest sample of the colour bands of a 16-bit raster over
// its valid pixels (alpha > 0 / not nodata), as read by ReadEvalRaster.
ValueRange16 ValidValueRange16(const std::string& path);

// Wraps an in-memory image (tests, non-file callers).
EvalRaster MakeEvalRaster(const cv::Mat& image8, const cv::Mat& valid = {});

enum class RegistrationMethod {
  kGeo,       // through the georeferencing
  kPoints,    // homography from point pairs
  kAuto,      // homography from SIFT + RANSAC
  kSameGrid,  // the mosaic is already in the reference pixel grid
};
std::string RegistrationMethodName(RegistrationMethod method);

struct PointPair {
  Eigen::Vector2d mosaic_px;     // OpenCV pixel coordinates in the mosaic
  Eigen::Vector2d reference_px;  // OpenCV pixel coordinates in the reference
  int line = 0;                  // line in the points file (0: not from a file)
};

struct PointResidual {
  int index = 0;  // 0-based index in the pairs given
  int line = 0;
  // |H * mosaic - reference| of the least-squares fit with all points (px).
  double residual_px = 0;
  // Distance between the reference point and where a fit to the other
  // points puts it (px): the error that names a wrong point.
  double leave_one_out_px = 0;
  // Flagged as likely wrong (see FitHomographyDlt).
  bool suspect = false;
};

struct HomographyFit {
  Eigen::Matrix3d reference_from_mosaic = Eigen::Matrix3d::Identity();
  std::vector<PointResidual> residuals;
  double rms_px = 0;
  // Ratio of the two smallest singular values of the normalised system
  // (small = well determined).
  double conditioning = 0;
};

// Normalised DLT homography by least squares from >= 4 pairs (non-finite and
// duplicate pairs are not usable). Throws evortho::Error (naming `source`)
// for fewer than 4 usable pairs or a degenerate configuration (collinear
// points). A point is `suspect` when its leave-one-out error exceeds
// max(3 px, 3x the median leave-one-out error); with exactly 5 points an
// outlier cannot be told apart (2 redundant equations), so nothing is
// flagged there and the report says so.
HomographyFit FitHomographyDlt(const std::vector<PointPair>& pairs, const std::string& source = "");

// Applies a homography to a point.
Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& p);

// Reads "mosaic_x,mosaic_y,ref_x,ref_y" pairs (header optional, '#' comments).
// With `map_units`, the values are map coordinates in each raster's own CRS
// and are converted to pixels through the (full-resolution) georeferencing.
std::vector<PointPair> ReadPointPairs(const std::string& path, bool map_units,
                                      const RasterInfo* mosaic_info,
                                      const RasterInfo* reference_info);

struct AutoRegistrationOptions {
  // Longest side of the downsampled copies used for the first match (px).
  int coarse_max_px = 1600;
  // Lowe's ratio test threshold.
  double ratio = 0.8;
  // RANSAC inlier threshold on the coarse copies (coarse reference px).
  double coarse_ransac_px = 3.0;
  // Minimum RANSAC inliers for a registration to count.
  int min_inliers = 20;
  // Refine with full-resolution features (skipped when nothing was
  // downsampled).
  bool refine = true;
  // Longest side used for the refinement (px); bounds SIFT time and memory.
  int refine_max_px = 6000;
  // Maximum SIFT features per image in each pass.
  int max_features = 8000;
  // Full-resolution matches must lie this close to the coarse homography
  // (full-resolution reference px), before RANSAC.
  double guide_px = 12.0;
  // RANSAC inlier threshold at full resolution (reference px).
  double refine_ransac_px = 1.5;

  bool Check(std::string* error) const;
};

struct RegistrationOptions {
  RegistrationMethod method = RegistrationMethod::kGeo;
  // Points file for kPoints.
  std::string points_path;
  // Points are map coordinates (both rasters georeferenced) instead of px.
  bool points_map_units = false;
  AutoRegistrationOptions auto_options;
  // Step of the grid on which CRS transformations are evaluated exactly
  // (reference px); in between they are interpolated bilinearly.
  int geo_grid_px = 16;

  bool Check(std::string* error) const;
};

struct Registration {
  bool ok = false;
  std::string failure_reason;  // when !ok
  RegistrationMethod method = RegistrationMethod::kGeo;
  // For every reference pixel the mosaic pixel sampled (CV_32FC1 each,
  // OpenCV pixel coordinates of the mosaic image as given).
  cv::Mat mosaic_x, mosaic_y;
  // Homography methods: reference_px = H * mosaic_px (full resolution).
  bool has_homography = false;
  Eigen::Matrix3d reference_from_mosaic = Eigen::Matrix3d::Identity();
  std::vector<PointResidual> residuals;  // kPoints
  double rms_px = 0;                     // kPoints: residual RMS; kAuto: inlier RMS
  int matches = 0;                       // kAuto: ratio-test matches (final pass)
  int inliers = 0;                       // kAuto: RANSAC inliers (final pass)
  std::vector<std::string> notes;        // things worth telling the user
};

// Registers `mosaic` onto `reference`. Data problems that make registration
// impossible (no overlap, too few matches) give ok = false with the reason;
// bad input (unreadable points file, degenerate points) throws evortho::Error.
// `mosaic_info`/`reference_info` (full-resolution file info) are used for
// map-unit points; may be null otherwise.
Registration Register(const RegistrationOptions& options, const EvalRaster& mosaic,
                      const EvalRaster& reference, const RasterInfo* mosaic_info = nullptr,
                      const RasterInfo* reference_info = nullptr);

// For kGeo: the part of the mosaic file (full-resolution pixels) that the
// reference covers, and the decimation that brings the mosaic near the
// reference's pixel size. Lets callers read only what is needed.
// Returns false when the two do not overlap.
bool GeoWindowOfMosaic(const RasterInfo& mosaic, const RasterInfo& reference, cv::Rect* window,
                       int* decimation);

// Samples the mosaic in the reference grid through `registration`: bilinear
// colour, and `valid` where all four source pixels are valid.
void WarpToReference(const Registration& registration, const EvalRaster& mosaic, cv::Mat* image,
                     cv::Mat* valid);

}  // namespace evortho
