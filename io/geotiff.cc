#include "io/geotiff.h"

#include <cmath>
#include <filesystem>
#include <memory>
#include <mutex>

#include <cpl_conv.h>
#include <cpl_error.h>
#include <cpl_string.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <gdalwarper.h>
#include <ogr_spatialref.h>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/image_io.h"

namespace evortho {
void EnsureGdalRegistered() {
  static std::once_flag once;
  std::call_once(once, [] { GDALAllRegister(); });
}

namespace {

void EnsureGdal() { EnsureGdalRegistered(); }

// Silences GDAL's stderr printing in a scope; errors are reported by us
// through evortho::Error with CPLGetLastErrorMsg().
class QuietGdal {
 public:
  QuietGdal() {
    CPLPushErrorHandler(CPLQuietErrorHandler);
    CPLErrorReset();
  }
  ~QuietGdal() { CPLPopErrorHandler(); }
};

std::string LastGdalError() {
  const char* msg = CPLGetLastErrorMsg();
  return (msg && *msg) ? std::string(": ") + msg : std::string();
}

GDALDataType GdalTypeFromDepth(int depth) {
  switch (depth) {
    case CV_8U:
      return GDT_Byte;
    case CV_16U:
      return GDT_UInt16;
    case CV_16S:
      return GDT_Int16;
    case CV_32S:
      return GDT_Int32;
    case CV_32F:
      return GDT_Float32;
    case CV_64F:
      return GDT_Float64;
    default:
      return GDT_Unknown;
  }
}

int DepthFromGdalType(GDALDataType t) {
  switch (t) {
    case GDT_Byte:
      return CV_8U;
    case GDT_UInt16:
      return CV_16U;
    case GDT_Int16:
      return CV_16S;
    case GDT_Int32:
      return CV_32S;
    case GDT_UInt32:
      return CV_64F;  // no OpenCV u32: widened
    case GDT_Float32:
      return CV_32F;
    case GDT_Float64:
      return CV_64F;
    default:
      return -1;
  }
}

// Band map that turns interleaved BGR(A) memory into RGB(A) bands.
std::vector<int> BandMap(int bands, bool swap_rb) {
  std::vector<int> map(bands);
  for (int i = 0; i < bands; ++i) map[i] = i + 1;
  if (swap_rb && bands >= 3) std::swap(map[0], map[2]);
  return map;
}

bool SetSrs(OGRSpatialReference* srs, const std::string& crs) {
  srs->SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  return srs->SetFromUserInput(crs.c_str()) == OGRERR_NONE;
}

RasterInfo InfoFromDataset(GDALDataset* ds, const std::string& path) {
  RasterInfo info;
  info.path = path;
  info.driver = ds->GetDriver() ? ds->GetDriver()->GetDescription() : "";
  info.width = ds->GetRasterXSize();
  info.height = ds->GetRasterYSize();
  info.bands = ds->GetRasterCount();
  if (info.bands < 1) throw Error("raster has no bands", path);
  GDALRasterBand* b1 = ds->GetRasterBand(1);
  info.cv_depth = DepthFromGdalType(b1->GetRasterDataType());
  if (info.cv_depth < 0)
    throw Error(Str() << "unsupported pixel type " << GDALGetDataTypeName(b1->GetRasterDataType()),
                path, "band 1");
  double gt[6];
  if (ds->GetGeoTransform(gt) == CE_None) {
    info.has_geotransform = true;
    for (int i = 0; i < 6; ++i) info.geotransform[i] = gt[i];
  }
  if (const OGRSpatialReference* srs = ds->GetSpatialRef()) {
    char* wkt = nullptr;
    if (srs->exportToWkt(&wkt) == OGRERR_NONE && wkt) info.crs_wkt = wkt;
    CPLFree(wkt);
    OGRSpatialReference copy(*srs);
    copy.AutoIdentifyEPSG();  // fills the code when GDAL recognises it
    const char* code = copy.GetAuthorityCode(nullptr);
    const char* name = copy.GetAuthorityName(nullptr);
    if (code && name && std::string(name) == "EPSG") info.epsg = std::atoi(code);
  }
  for (int b = 1; b <= info.bands; ++b) {
    GDALRasterBand* band = ds->GetRasterBand(b);
    info.color_interp.push_back(GDALGetColorInterpretationName(band->GetColorInterpretation()));
    int has = 0;
    const double nd = band->GetNoDataValue(&has);
    info.nodata.push_back(has ? std::optional<double>(nd) : std::nullopt);
  }
  info.has_alpha = info.bands >= 2 && info.color_interp.back() == "Alpha";
  info.is_rgb = info.bands >= 3 && info.color_interp[0] == "Red" &&
                info.color_interp[1] == "Green" && info.color_interp[2] == "Blue";
  b1->GetBlockSize(&info.block_width, &info.block_height);
  info.overview_count = b1->GetOverviewCount();
  auto md = [&](const char* key) {
    const char* v = ds->GetMetadataItem(key, "IMAGE_STRUCTURE");
    return std::string(v ? v : "");
  };
  info.compression = md("COMPRESSION");
  info.layout = md("LAYOUT");
  info.predictor = md("PREDICTOR");
  // BigTIFF: the TIFF header's version word is 43 instead of 42.
  if (info.driver == "GTiff" || info.driver == "COG") {
    if (FILE* f = std::fopen(path.c_str(), "rb")) {
      unsigned char h[4] = {0, 0, 0, 0};
      if (std::fread(h, 1, 4, f) == 4) info.bigtiff = (h[0] == 'I' ? h[2] : h[3]) == 43;
      std::fclose(f);
    }
  }
  return info;
}

}  // namespace

std::string CrsFromEpsg(int epsg) { return "EPSG:" + std::to_string(epsg); }

int EpsgFromCrs(const std::string& crs) {
  EnsureGdal();
  QuietGdal quiet;
  OGRSpatialReference srs;
  if (!SetSrs(&srs, crs)) return 0;
  srs.AutoIdentifyEPSG();
  const char* code = srs.GetAuthorityCode(nullptr);
  const char* name = srs.GetAuthorityName(nullptr);
  if (code && name && std::string(name) == "EPSG") return std::atoi(code);
  return 0;
}

Eigen::Vector2d RasterInfo::GeoFromPixel(double col, double row) const {
  const auto& g = geotransform;
  return Eigen::Vector2d(g[0] + col * g[1] + row * g[2], g[3] + col * g[4] + row * g[5]);
}

Eigen::Vector2d RasterInfo::PixelFromGeo(double x, double y) const {
  const auto& g = geotransform;
  const double det = g[1] * g[5] - g[2] * g[4];
  if (std::abs(det) < 1e-300) throw Error("geotransform not invertible", path);
  const double dx = x - g[0], dy = y - g[3];
  return Eigen::Vector2d((g[5] * dx - g[2] * dy) / det, (-g[4] * dx + g[1] * dy) / det);
}

// ---------------------------------------------------------------- reader

struct GeoRaster::Impl {
  GDALDatasetUniquePtr ds;
  RasterInfo info;
};

GeoRaster::GeoRaster(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GeoRaster::GeoRaster(GeoRaster&&) noexcept = default;
GeoRaster& GeoRaster::operator=(GeoRaster&&) noexcept = default;
GeoRaster::~GeoRaster() = default;

GeoRaster GeoRaster::Open(const std::string& path) {
  EnsureGdal();
  if (!std::filesystem::exists(path)) throw Error("file not found", path);
  QuietGdal quiet;
  auto impl = std::make_unique<Impl>();
  impl->ds = GDALDatasetUniquePtr(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY,
                                                    nullptr, nullptr, nullptr));
  if (!impl->ds) throw Error("cannot open raster" + LastGdalError(), path);
  impl->info = InfoFromDataset(impl->ds.get(), path);
  return GeoRaster(std::move(impl));
}

const RasterInfo& GeoRaster::info() const { return impl_->info; }

cv::Mat GeoRaster::Read(const cv::Rect& window, bool bgr_order) const {
  const RasterInfo& info = impl_->info;
  const cv::Rect r = window & cv::Rect(0, 0, info.width, info.height);
  cv::Mat out(std::max(r.height, 0), std::max(r.width, 0), CV_MAKETYPE(info.cv_depth, info.bands));
  if (r.area() <= 0) return out;
  std::vector<int> map = BandMap(info.bands, bgr_order && info.is_rgb);
  const int es = static_cast<int>(out.elemSize1());
  QuietGdal quiet;
  const CPLErr err = impl_->ds->RasterIO(GF_Read, r.x, r.y, r.width, r.height, out.data, r.width,
                                         r.height, GdalTypeFromDepth(info.cv_depth), info.bands,
                                         map.data(), static_cast<GSpacing>(es) * info.bands,
                                         static_cast<GSpacing>(out.step), es, nullptr);
  if (err != CE_None) throw Error("cannot read pixels" + LastGdalError(), info.path);
  return out;
}

cv::Mat GeoRaster::ReadAll(bool bgr_order) const {
  return Read(cv::Rect(0, 0, impl_->info.width, impl_->info.height), bgr_order);
}

cv::Mat GeoRaster::ReadBandAsDouble(int band, const cv::Rect& window) const {
  const RasterInfo& info = impl_->info;
  if (band < 1 || band > info.bands) throw Error(Str() << "no band " << band, info.path);
  const cv::Rect r = window & cv::Rect(0, 0, info.width, info.height);
  cv::Mat out(std::max(r.height, 0), std::max(r.width, 0), CV_64F);
  if (r.area() <= 0) return out;
  QuietGdal quiet;
  GDALRasterBand* b = impl_->ds->GetRasterBand(band);
  if (b->RasterIO(GF_Read, r.x, r.y, r.width, r.height, out.data, r.width, r.height, GDT_Float64,
                  sizeof(double), static_cast<GSpacing>(out.step), nullptr) != CE_None)
    throw Error("cannot read pixels" + LastGdalError(), info.path, Str() << "band " << band);
  if (const auto& nd = info.nodata[band - 1]) {
    for (int y = 0; y < out.rows; ++y) {
      double* p = out.ptr<double>(y);
      for (int x = 0; x < out.cols; ++x)
        if (p[x] == *nd || (std::isnan(*nd) && std::isnan(p[x])))
          p[x] = std::numeric_limits<double>::quiet_NaN();
    }
  }
  return out;
}

RasterInfo ReadRasterInfo(const std::string& path) { return GeoRaster::Open(path).info(); }

// ---------------------------------------------------------------- writer

bool GeoTiffWriterOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (tile_size < 16 || tile_size % 16 != 0 || tile_size > 8192)
    return fail("tile_size must be a multiple of 16 in [16, 8192]");
  if (compress != "DEFLATE" && compress != "LZW" && compress != "ZSTD" && compress != "NONE")
    return fail("compress must be DEFLATE, LZW, ZSTD or NONE");
  if (bigtiff != "IF_SAFER" && bigtiff != "YES" && bigtiff != "NO" && bigtiff != "IF_NEEDED")
    return fail("bigtiff must be IF_SAFER, YES, NO or IF_NEEDED");
  for (int f : overview_factors)
    if (f < 2) return fail("overview factors must be >= 2");
  if (gdal_cache_mb < 8) return fail("gdal_cache_mb must be >= 8");
  for (const auto& o : extra_creation_options)
    if (o.find('=') == std::string::npos) return fail("creation option without '=': " + o);
  return true;
}

struct GeoTiffWriter::Impl {
  std::string path;      // final
  std::string tmp_path;  // GTiff being written
  GeoTiffWriterOptions options;
  int width = 0, height = 0, bands = 0, depth = 0;
  GDALDatasetUniquePtr ds;
  bool closed = false;

  CPLStringList CreationOptions(bool for_cog) const {
    CPLStringList co;
    if (!for_cog) {
      co.SetNameValue("TILED", "YES");
      co.SetNameValue("BLOCKXSIZE", std::to_string(options.tile_size).c_str());
      co.SetNameValue("BLOCKYSIZE", std::to_string(options.tile_size).c_str());
    } else {
      co.SetNameValue("BLOCKSIZE", std::to_string(options.tile_size).c_str());
    }
    co.SetNameValue("COMPRESS", options.compress.c_str());
    if (options.predictor && options.compress != "NONE") {
      if (for_cog)
        co.SetNameValue("PREDICTOR", "YES");
      else
        co.SetNameValue("PREDICTOR", (depth == CV_32F || depth == CV_64F) ? "3" : "2");
    }
    co.SetNameValue("BIGTIFF", options.bigtiff.c_str());
    if (!for_cog) {
      co.SetNameValue("PHOTOMETRIC", bands - (options.alpha ? 1 : 0) >= 3 ? "RGB" : "MINISBLACK");
      if (options.alpha) co.SetNameValue("ALPHA", "UNASSOCIATED");
    }
    for (const auto& o : options.extra_creation_options) co.AddString(o.c_str());
    return co;
  }
};

GeoTiffWriter::GeoTiffWriter(const std::string& path, int width, int height, int bands,
                             int cv_depth, const GeoTransform& geotransform, const std::string& crs,
                             const GeoTiffWriterOptions& options)
    : impl_(std::make_unique<Impl>()) {
  EnsureGdal();
  std::string why;
  if (!options.Check(&why)) throw Error("invalid GeoTIFF options: " + why, path);
  if (width <= 0 || height <= 0 || bands <= 0)
    throw Error(Str() << "invalid raster size " << width << "x" << height << "x" << bands, path);
  if (options.alpha && bands < 2) throw Error("an alpha band needs at least 2 bands", path);
  const GDALDataType type = GdalTypeFromDepth(cv_depth);
  if (type == GDT_Unknown) throw Error("unsupported pixel depth", path);
  Impl& m = *impl_;
  m.path = path;
  m.options = options;
  m.width = width;
  m.height = height;
  m.bands = bands;
  m.depth = cv_depth;
  m.tmp_path = TemporaryPathFor(options.cog ? path + ".gtiff.tif" : path);

  // Bound GDAL's block cache: the streamed write never holds more than this.
  if (GDALGetCacheMax64() > static_cast<GIntBig>(options.gdal_cache_mb) << 20)
    GDALSetCacheMax64(static_cast<GIntBig>(options.gdal_cache_mb) << 20);

  OGRSpatialReference srs;
  {
    QuietGdal quiet;
    if (!SetSrs(&srs, crs)) throw Error("unknown CRS '" + crs + "'", path, "crs");
  }
  GDALDriver* drv = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (!drv) throw Error("GDAL has no GTiff driver", path);
  QuietGdal quiet;
  CPLStringList co = m.CreationOptions(false);
  m.ds =
      GDALDatasetUniquePtr(drv->Create(m.tmp_path.c_str(), width, height, bands, type, co.List()));
  if (!m.ds) throw Error("cannot create GeoTIFF" + LastGdalError(), path);
  double gt[6];
  for (int i = 0; i < 6; ++i) gt[i] = geotransform[i];
  if (m.ds->SetGeoTransform(gt) != CE_None || m.ds->SetSpatialRef(&srs) != CE_None)
    throw Error("cannot set georeferencing" + LastGdalError(), path);
  const int colour_bands = bands - (options.alpha ? 1 : 0);
  for (int b = 1; b <= bands; ++b) {
    GDALRasterBand* band = m.ds->GetRasterBand(b);
    GDALColorInterp ci = GCI_Undefined;
    if (options.alpha && b == bands)
      ci = GCI_AlphaBand;
    else if (colour_bands >= 3 && b <= 3)
      ci = b == 1 ? GCI_RedBand : b == 2 ? GCI_GreenBand : GCI_BlueBand;
    else if (colour_bands == 1 && b == 1)
      ci = GCI_GrayIndex;
    band->SetColorInterpretation(ci);
    if (options.nodata) band->SetNoDataValue(*options.nodata);
  }
}

GeoTiffWriter::~GeoTiffWriter() {
  if (!impl_ || impl_->closed) return;
  impl_->ds.reset();
  std::error_code ec;
  std::filesystem::remove(impl_->tmp_path, ec);
}

int GeoTiffWriter::width() const { return impl_->width; }
int GeoTiffWriter::height() const { return impl_->height; }
int GeoTiffWriter::bands() const { return impl_->bands; }

void GeoTiffWriter::Write(int x, int y, const cv::Mat& block) {
  Impl& m = *impl_;
  EVORTHO_CHECK(!m.closed && m.ds);
  EVORTHO_CHECK(block.channels() == m.bands && block.depth() == m.depth);
  EVORTHO_CHECK(x >= 0 && y >= 0 && x + block.cols <= m.width && y + block.rows <= m.height);
  if (block.empty()) return;
  const bool swap = m.bands - (m.options.alpha ? 1 : 0) >= 3;
  std::vector<int> map = BandMap(m.bands, swap);
  const int es = static_cast<int>(block.elemSize1());
  QuietGdal quiet;
  const CPLErr err = m.ds->RasterIO(
      GF_Write, x, y, block.cols, block.rows, const_cast<uchar*>(block.data), block.cols,
      block.rows, GdalTypeFromDepth(m.depth), m.bands, map.data(),
      static_cast<GSpacing>(es) * m.bands, static_cast<GSpacing>(block.step), es, nullptr);
  if (err != CE_None) throw Error("cannot write pixels" + LastGdalError(), m.path);
}

void GeoTiffWriter::Close() {
  Impl& m = *impl_;
  if (m.closed) return;
  QuietGdal quiet;
  if (!m.options.overview_factors.empty() && !m.options.cog) {
    std::vector<int> f = m.options.overview_factors;
    // Overviews inside the file, compressed like it.
    CPLSetThreadLocalConfigOption("COMPRESS_OVERVIEW", m.options.compress.c_str());
    const CPLErr err =
        m.ds->BuildOverviews(m.options.overview_resampling.c_str(), static_cast<int>(f.size()),
                             f.data(), 0, nullptr, nullptr, nullptr, nullptr);
    CPLSetThreadLocalConfigOption("COMPRESS_OVERVIEW", nullptr);
    if (err != CE_None) throw Error("cannot build overviews" + LastGdalError(), m.path);
  }
  m.ds->FlushCache(true);
  if (CPLGetLastErrorType() == CE_Failure)
    throw Error("cannot flush GeoTIFF" + LastGdalError(), m.path);
  m.ds.reset();  // closes the file
  if (m.options.cog) {
    const std::string cog_tmp = TemporaryPathFor(m.path);
    CPLStringList argv;
    argv.AddString("-of");
    argv.AddString("COG");
    CPLStringList co = m.CreationOptions(true);
    for (int i = 0; i < co.size(); ++i) {
      argv.AddString("-co");
      argv.AddString(co[i]);
    }
    argv.AddString("-co");
    argv.AddString(("OVERVIEW_RESAMPLING=" + m.options.overview_resampling).c_str());
    GDALTranslateOptions* topt = GDALTranslateOptionsNew(argv.List(), nullptr);
    GDALDatasetH src = GDALOpen(m.tmp_path.c_str(), GA_ReadOnly);
    int usage_error = 0;
    GDALDatasetH dst = src ? GDALTranslate(cog_tmp.c_str(), src, topt, &usage_error) : nullptr;
    const std::string why = LastGdalError();
    GDALTranslateOptionsFree(topt);
    if (dst) GDALClose(dst);
    if (src) GDALClose(src);
    std::error_code ec;
    std::filesystem::remove(m.tmp_path, ec);
    if (!dst) {
      std::filesystem::remove(cog_tmp, ec);
      m.closed = true;
      throw Error("cannot convert to COG" + why, m.path);
    }
    m.tmp_path = cog_tmp;
  }
  m.closed = true;
  CommitTemporary(m.tmp_path, m.path);
}

void WriteVrt(const std::string& vrt_path, const std::vector<std::string>& sources,
              const GeoTransform& geotransform, int width, int height) {
  EnsureGdal();
  if (sources.empty()) throw Error("no source rasters for the VRT", vrt_path);
  CPLStringList names;
  for (const std::string& src : sources)
    names.AddString(std::filesystem::absolute(src).string().c_str());
  const double x0 = geotransform[0], y0 = geotransform[3];
  const double x1 = x0 + width * geotransform[1], y1 = y0 + height * geotransform[5];
  CPLStringList args;
  for (const std::string& a :
       {std::string("-te"), FormatDouble(x0), FormatDouble(std::min(y0, y1)), FormatDouble(x1),
        FormatDouble(std::max(y0, y1)), std::string("-tr"), FormatDouble(geotransform[1]),
        FormatDouble(std::abs(geotransform[5]))})
    args.AddString(a.c_str());
  std::unique_ptr<GDALBuildVRTOptions, decltype(&GDALBuildVRTOptionsFree)> options(
      GDALBuildVRTOptionsNew(args.List(), nullptr), GDALBuildVRTOptionsFree);
  if (!options) throw Error("bad VRT options: " + LastGdalError(), vrt_path);
  const std::string tmp = vrt_path + ".tmp.vrt";
  int usage_error = 0;
  GDALDatasetH ds =
      GDALBuildVRT(tmp.c_str(), names.size(), nullptr, names.List(), options.get(), &usage_error);
  if (!ds || usage_error) {
    if (ds) GDALClose(ds);
    throw Error("cannot build the VRT: " + LastGdalError(), vrt_path);
  }
  GDALClose(ds);  // writes the file
  std::error_code ec;
  std::filesystem::rename(tmp, vrt_path, ec);
  if (ec) throw Error("cannot move the VRT into place: " + ec.message(), vrt_path);
}

void WriteGeoTiff(const std::string& path, const cv::Mat& image, const GeoTransform& geotransform,
                  const std::string& crs, const GeoTiffWriterOptions& options) {
  GeoTiffWriter w(path, image.cols, image.rows, image.channels(), image.depth(), geotransform, crs,
                  options);
  w.Write(0, 0, image);
  w.Close();
}

// ---------------------------------------------------------------- reprojection

std::vector<Eigen::Vector3d> TransformPoints(const std::string& src_crs, const std::string& dst_crs,
                                             const std::vector<Eigen::Vector3d>& points) {
  EnsureGdal();
  QuietGdal quiet;
  OGRSpatialReference src, dst;
  if (!SetSrs(&src, src_crs)) throw Error("unknown CRS '" + src_crs + "'", "", "crs");
  if (!SetSrs(&dst, dst_crs)) throw Error("unknown CRS '" + dst_crs + "'", "", "crs");
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&src, &dst));
  if (!ct) throw Error("no transformation between CRSs" + LastGdalError());
  std::vector<double> x(points.size()), y(points.size()), z(points.size());
  for (size_t i = 0; i < points.size(); ++i) {
    x[i] = points[i].x();
    y[i] = points[i].y();
    z[i] = points[i].z();
  }
  std::vector<int> ok(points.size(), 0);
  if (!points.empty() &&
      !ct->Transform(static_cast<int>(points.size()), x.data(), y.data(), z.data(), ok.data())) {
    // Some points failed; the per-point flags say which.
  }
  std::vector<Eigen::Vector3d> out(points.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t i = 0; i < points.size(); ++i)
    out[i] = ok[i] ? Eigen::Vector3d(x[i], y[i], z[i]) : Eigen::Vector3d(nan, nan, nan);
  return out;
}

cv::Mat WarpBandToGrid(const std::string& path, int band, const GeoTransform& dst_geotransform,
                       const std::string& dst_crs, cv::Size size, const std::string& resampling) {
  EnsureGdal();
  GeoRaster src = GeoRaster::Open(path);
  const RasterInfo& info = src.info();
  if (!info.has_geotransform) throw Error("raster has no geotransform", path);
  if (info.crs_wkt.empty()) throw Error("raster has no CRS", path, "crs");
  if (band < 1 || band > info.bands) throw Error(Str() << "no band " << band, path);
  QuietGdal quiet;
  OGRSpatialReference dst_srs;
  if (!SetSrs(&dst_srs, dst_crs)) throw Error("unknown CRS '" + dst_crs + "'", path, "crs");
  GDALDriver* mem = GetGDALDriverManager()->GetDriverByName("MEM");
  GDALDatasetUniquePtr dst(mem->Create("", size.width, size.height, 1, GDT_Float64, nullptr));
  double gt[6];
  for (int i = 0; i < 6; ++i) gt[i] = dst_geotransform[i];
  dst->SetGeoTransform(gt);
  dst->SetSpatialRef(&dst_srs);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  dst->GetRasterBand(1)->SetNoDataValue(nan);
  dst->GetRasterBand(1)->Fill(nan);

  GDALResampleAlg alg = GRA_Bilinear;
  if (resampling == "near")
    alg = GRA_NearestNeighbour;
  else if (resampling == "cubic")
    alg = GRA_Cubic;
  else if (resampling == "average")
    alg = GRA_Average;
  else if (resampling != "bilinear")
    throw Error("unknown resampling '" + resampling + "'", path);
  // Every GDAL handle is owned, so a throw below leaks nothing.
  struct CloseDataset {
    void operator()(void* ds) const { GDALClose(ds); }
  };
  struct DestroyWarpOptions {
    void operator()(GDALWarpOptions* wo) const {
      if (wo->pTransformerArg) GDALDestroyGenImgProjTransformer(wo->pTransformerArg);
      GDALDestroyWarpOptions(wo);
    }
  };
  std::unique_ptr<void, CloseDataset> src_ds(GDALOpen(path.c_str(), GA_ReadOnly));
  if (!src_ds) throw Error("cannot open raster" + LastGdalError(), path);
  std::unique_ptr<GDALWarpOptions, DestroyWarpOptions> wo(GDALCreateWarpOptions());
  wo->hSrcDS = src_ds.get();
  wo->hDstDS = dst.get();
  wo->nBandCount = 1;
  wo->panSrcBands = static_cast<int*>(CPLMalloc(sizeof(int)));
  wo->panDstBands = static_cast<int*>(CPLMalloc(sizeof(int)));
  wo->panSrcBands[0] = band;
  wo->panDstBands[0] = 1;
  wo->eResampleAlg = alg;
  if (const auto& nd = info.nodata[band - 1]) {
    wo->padfSrcNoDataReal = static_cast<double*>(CPLMalloc(sizeof(double)));
    wo->padfSrcNoDataReal[0] = *nd;
  }
  wo->padfDstNoDataReal = static_cast<double*>(CPLMalloc(sizeof(double)));
  wo->padfDstNoDataReal[0] = nan;
  wo->papszWarpOptions = CSLSetNameValue(wo->papszWarpOptions, "INIT_DEST", "NO_DATA");
  wo->pTransformerArg = GDALCreateGenImgProjTransformer2(src_ds.get(), dst.get(), nullptr);
  if (!wo->pTransformerArg)
    throw Error("cannot transform between the raster's CRS and " + dst_crs + LastGdalError(), path,
                "crs");
  wo->pfnTransformer = GDALGenImgProjTransform;
  CPLErr err = CE_None;
  {
    GDALWarpOperation op;
    err = op.Initialize(wo.get());
    if (err == CE_None) err = op.ChunkAndWarpImage(0, 0, size.width, size.height);
  }
  const std::string why = LastGdalError();
  if (err != CE_None) throw Error("cannot warp raster" + why, path);
  cv::Mat out(size, CV_64F);
  if (dst->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, size.width, size.height, out.data, size.width,
                                      size.height, GDT_Float64, 0, 0, nullptr) != CE_None)
    throw Error("cannot read warped raster" + LastGdalError(), path);
  return out;
}

}  // namespace evortho
