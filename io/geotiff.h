// Georeferenced rasters through GDAL: a reader for any GDAL raster (any CRS),
// a streaming tiled GeoTIFF writer (tiles written as they are produced, never
// a whole-raster buffer), overviews, Cloud Optimized GeoTIFF conversion, and
// reprojection helpers (OGRCoordinateTransformation, GDALWarp).
//
// Layout follows what OpenDroneMap writes for orthophotos: tiled 512x512,
// DEFLATE with a predictor, BIGTIFF when needed, an alpha band, overviews.
// Specs: GeoTIFF (OGC 19-008r4), COG (OGC 21-026), GDAL GTiff/COG drivers.
//
// Channel order: like io/image_io.h, cv::Mat colour pixels are BGR(A) in
// memory; files store RGB(A). Readers and writers swap when bands >= 3 and the
// file's colour interpretation says RGB (pass bgr_order = false to get the
// file's band order unchanged).
#pragma once

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

namespace evortho {

// GDAL affine geotransform: for pixel corner coordinates (col, row), with
// (0, 0) the top-left corner of the top-left pixel,
//   x = gt[0] + col * gt[1] + row * gt[2],  y = gt[3] + col * gt[4] + row * gt[5].
using GeoTransform = std::array<double, 6>;

// Registers GDAL's drivers once (GDALAllRegister is not thread-safe).
void EnsureGdalRegistered();

// CRS definition string for an EPSG code ("EPSG:32614"); any string GDAL's
// OGRSpatialReference::SetFromUserInput accepts can be used where a CRS is
// asked for (WKT, PROJ, "EPSG:n").
std::string CrsFromEpsg(int epsg);
// The EPSG code of a CRS definition, 0 when it has none / is invalid.
int EpsgFromCrs(const std::string& crs);

struct RasterInfo {
  std::string path;
  std::string driver;  // GDAL short name, e.g. "GTiff"
  int width = 0;
  int height = 0;
  int bands = 0;
  int cv_depth = 0;  // CV_8U, CV_16U, CV_16S, CV_32S, CV_32F or CV_64F
  bool has_geotransform = false;
  GeoTransform geotransform{0, 1, 0, 0, 0, 1};
  std::string crs_wkt;  // empty: no CRS
  int epsg = 0;         // 0: unknown
  // Colour interpretation per band: "Gray", "Red", "Green", "Blue", "Alpha",
  // "Undefined", ...
  std::vector<std::string> color_interp;
  std::vector<std::optional<double>> nodata;  // per band
  bool has_alpha = false;                     // the last band is an alpha band
  bool is_rgb = false;                        // bands 1..3 are R, G, B
  int block_width = 0;                        // natural block size of band 1
  int block_height = 0;
  int overview_count = 0;   // of band 1
  std::string compression;  // IMAGE_STRUCTURE COMPRESSION ("DEFLATE", ...)
  std::string layout;       // IMAGE_STRUCTURE LAYOUT ("COG" for COGs)
  std::string predictor;    // IMAGE_STRUCTURE PREDICTOR, when set
  bool bigtiff = false;     // file is BigTIFF

  // Georeferenced position (x, y) of pixel-corner coordinates (col, row).
  Eigen::Vector2d GeoFromPixel(double col, double row) const;
  // Inverse of GeoFromPixel (throws evortho::Error if not invertible).
  Eigen::Vector2d PixelFromGeo(double x, double y) const;
};

// Read-only access to a georeferenced raster. Movable, not copyable.
class GeoRaster {
 public:
  // Throws evortho::Error naming the file when missing or not a raster.
  static GeoRaster Open(const std::string& path);
  GeoRaster(GeoRaster&&) noexcept;
  GeoRaster& operator=(GeoRaster&&) noexcept;
  ~GeoRaster();

  const RasterInfo& info() const;

  // All bands of a window (clipped to the raster: the returned Mat has the
  // clipped size), interleaved, in the raster's own depth. RGB(A) files come
  // back as BGR(A) when bgr_order.
  cv::Mat Read(const cv::Rect& window, bool bgr_order = true) const;
  cv::Mat ReadAll(bool bgr_order = true) const;
  // One band (1-based) of a window as CV_64F with nodata values set to NaN.
  cv::Mat ReadBandAsDouble(int band, const cv::Rect& window) const;

 private:
  struct Impl;
  explicit GeoRaster(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

RasterInfo ReadRasterInfo(const std::string& path);

struct GeoTiffWriterOptions {
  // Tile width and height in pixels (multiple of 16, as TIFF requires).
  int tile_size = 512;
  // TIFF compression: "DEFLATE", "LZW", "ZSTD", "NONE".
  std::string compress = "DEFLATE";
  // Horizontal differencing predictor (2 for integers, 3 for floats).
  bool predictor = true;
  // "IF_SAFER" (GDAL estimates; BigTIFF when the file could exceed 4 GB),
  // "YES", "NO", "IF_NEEDED".
  std::string bigtiff = "IF_SAFER";
  // The last band is an (unassociated) alpha band.
  bool alpha = true;
  // Nodata value written to every band (not with alpha normally).
  std::optional<double> nodata;
  // Overview decimation factors built at Close(), e.g. {2, 4, 8, 16}.
  std::vector<int> overview_factors;
  // GDAL overview resampling ("AVERAGE", "NEAREST", "GAUSS", ...).
  std::string overview_resampling = "AVERAGE";
  // Convert to a Cloud Optimized GeoTIFF at Close() (GDAL's COG driver,
  // overviews generated automatically by it).
  bool cog = false;
  // Extra GDAL creation options "KEY=VALUE", passed unchanged to GTiff (and
  // COG when converting).
  std::vector<std::string> extra_creation_options;
  // GDAL block cache (MB) while writing; bounds memory of streamed writes.
  int gdal_cache_mb = 256;

  bool Check(std::string* error) const;
};

// Streams tiles into a tiled GeoTIFF at a temporary name; Close() builds the
// overviews / COG and renames onto `path`. Destroyed without Close(), it
// removes the temporary file (no partial output under the final name).
class GeoTiffWriter {
 public:
  // `crs`: "EPSG:n", WKT or PROJ. `cv_depth`: CV_8U, CV_16U, CV_32F, ...
  GeoTiffWriter(const std::string& path, int width, int height, int bands, int cv_depth,
                const GeoTransform& geotransform, const std::string& crs,
                const GeoTiffWriterOptions& options);
  ~GeoTiffWriter();
  GeoTiffWriter(const GeoTiffWriter&) = delete;
  GeoTiffWriter& operator=(const GeoTiffWriter&) = delete;

  int width() const;
  int height() const;
  int bands() const;

  // Writes `block` (channels == bands, depth == cv_depth; BGR(A) order for
  // >= 3 bands) with its top-left pixel at (x, y). Any size and position
  // inside the raster; tile-aligned blocks are the efficient case. Not
  // thread-safe: call from one thread.
  void Write(int x, int y, const cv::Mat& block);
  // Finishes: overviews, COG conversion, rename to the final path.
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes a whole in-memory image as a GeoTIFF (small rasters, tests).
void WriteGeoTiff(const std::string& path, const cv::Mat& image, const GeoTransform& geotransform,
                  const std::string& crs, const GeoTiffWriterOptions& options);

// Writes a GDAL VRT mosaic of `sources` (rasters with the same bands and CRS)
// at `vrt_path` over exactly the grid `geotransform` x `width` x `height`
// (GDALBuildVRT; sources referenced by absolute path, no-data where none
// covers). Throws evortho::Error naming the VRT on failure.
void WriteVrt(const std::string& vrt_path, const std::vector<std::string>& sources,
              const GeoTransform& geotransform, int width, int height);

// Transforms points (x, y, z) between two CRSs with traditional GIS axis order
// (x = longitude / easting). Throws evortho::Error if the CRSs are invalid.
std::vector<Eigen::Vector3d> TransformPoints(const std::string& src_crs, const std::string& dst_crs,
                                             const std::vector<Eigen::Vector3d>& points);

// Warps band `band` (1-based) of the raster at `path` (any CRS) onto a grid in
// `dst_crs` (GDALWarp; resampling "near", "bilinear", "cubic", "average").
// Returns CV_64F of `size` with NaN where the source has no data or does not
// reach. Throws evortho::Error when the source has no CRS or geotransform.
cv::Mat WarpBandToGrid(const std::string& path, int band, const GeoTransform& dst_geotransform,
                       const std::string& dst_crs, cv::Size size,
                       const std::string& resampling = "bilinear");

}  // namespace evortho
