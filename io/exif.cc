#include "io/exif.h"

#include <algorithm>
#include <cmath>
#include <ctime>
#include <filesystem>
#include <regex>
#include <vector>

#include <gdal_priv.h>

#include "core/error.h"
#include "io/geotiff.h"

namespace evortho {
namespace {

std::vector<double> ParseNumbers(const std::string& value) {
  std::vector<double> out;
  const char* p = value.c_str();
  while (*p) {
    if ((*p >= '0' && *p <= '9') || *p == '-' || *p == '+' || *p == '.') {
      char* end = nullptr;
      const double v = std::strtod(p, &end);
      if (end == p) {
        ++p;
        continue;
      }
      out.push_back(v);
      p = end;
    } else {
      ++p;
    }
  }
  return out;
}

std::optional<std::string> Item(GDALDataset* ds, const char* key, const char* domain = nullptr) {
  const char* v = ds->GetMetadataItem(key, domain);
  if (!v || !*v) return std::nullopt;
  return std::string(v);
}

std::optional<double> XmpValue(const std::string& xmp, const std::string& key) {
  // Attribute form drone-dji:Key="1.0" (or '1.0') or element form
  // <drone-dji:Key>1.0<.
  const std::regex attr(key + "\\s*=\\s*[\"']\\s*([-+0-9.eE]+)\\s*[\"']");
  const std::regex elem("<" + key + ">\\s*([-+0-9.eE]+)\\s*<");
  std::smatch m;
  if (std::regex_search(xmp, m, attr) || std::regex_search(xmp, m, elem)) {
    const double v = std::strtod(m[1].str().c_str(), nullptr);
    if (std::isfinite(v)) return v;
  }
  return std::nullopt;
}

std::optional<double> ParseDateTime(const std::string& s) {
  std::tm tm{};
  if (sscanf(s.c_str(), "%d:%d:%d %d:%d:%d", &tm.tm_year, &tm.tm_mon, &tm.tm_mday, &tm.tm_hour,
             &tm.tm_min, &tm.tm_sec) != 6)
    return std::nullopt;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  const time_t t = timegm(&tm);
  if (t == static_cast<time_t>(-1)) return std::nullopt;
  return static_cast<double>(t);
}

}  // namespace

std::optional<double> ParseExifDms(const std::string& value) {
  const auto v = ParseNumbers(value);
  if (v.empty()) return std::nullopt;
  double deg = v[0];
  if (v.size() > 1) deg += v[1] / 60.0;
  if (v.size() > 2) deg += v[2] / 3600.0;
  if (!std::isfinite(deg)) return std::nullopt;
  return deg;
}

std::optional<double> ParseExifNumber(const std::string& value) {
  const auto v = ParseNumbers(value);
  if (v.empty() || !std::isfinite(v[0])) return std::nullopt;
  return v[0];
}

ExifInfo ReadExif(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error("file not found", path);
  EnsureGdalRegistered();  // frames are read from OpenMP threads
  CPLPushErrorHandler(CPLQuietErrorHandler);
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  CPLPopErrorHandler();
  if (!ds) throw Error("cannot read image metadata (corrupt or unsupported file)", path);
  ExifInfo info;
  info.width = ds->GetRasterXSize();
  info.height = ds->GetRasterYSize();
  info.bands = ds->GetRasterCount();
  if (info.bands > 0) {
    const GDALDataType t = ds->GetRasterBand(1)->GetRasterDataType();
    info.bits_per_sample = t == GDT_Byte ? 8 : t == GDT_UInt16 ? 16 : 0;
  }
  if (auto v = Item(ds.get(), "EXIF_Make")) info.make = *v;
  if (auto v = Item(ds.get(), "EXIF_Model")) info.model = *v;
  if (auto v = Item(ds.get(), "EXIF_DateTimeOriginal")) info.t_s = ParseDateTime(*v);

  auto lat = Item(ds.get(), "EXIF_GPSLatitude");
  auto lon = Item(ds.get(), "EXIF_GPSLongitude");
  if (lat && lon) {
    auto la = ParseExifDms(*lat), lo = ParseExifDms(*lon);
    if (la && lo) {
      Geodetic g;
      g.lat_deg = *la;
      g.lon_deg = *lo;
      if (auto r = Item(ds.get(), "EXIF_GPSLatitudeRef"); r && (*r)[0] == 'S')
        g.lat_deg = -g.lat_deg;
      if (auto r = Item(ds.get(), "EXIF_GPSLongitudeRef"); r && (*r)[0] == 'W')
        g.lon_deg = -g.lon_deg;
      g.alt_m = 0;
      if (auto a = Item(ds.get(), "EXIF_GPSAltitude")) {
        if (auto av = ParseExifNumber(*a)) g.alt_m = *av;
        // AltitudeRef 1 = below sea level.
        if (auto r = Item(ds.get(), "EXIF_GPSAltitudeRef");
            r && (r->find("01") != std::string::npos || *r == "1"))
          g.alt_m = -g.alt_m;
      }
      info.gps = g;
    }
  }
  if (auto v = Item(ds.get(), "EXIF_GPSHPositioningError")) info.gps_h_acc_m = ParseExifNumber(*v);
  if (auto v = Item(ds.get(), "EXIF_FocalLength")) info.focal_length_mm = ParseExifNumber(*v);
  if (auto v = Item(ds.get(), "EXIF_FocalLengthIn35mmFilm"))
    info.focal_length_35mm = ParseExifNumber(*v);
  if (auto v = Item(ds.get(), "EXIF_FocalPlaneXResolution"))
    info.focal_plane_x_res = ParseExifNumber(*v);
  if (auto v = Item(ds.get(), "EXIF_FocalPlaneResolutionUnit")) {
    if (auto u = ParseExifNumber(*v)) info.focal_plane_unit = static_cast<int>(*u);
  }

  char** xmp = ds->GetMetadata("xml:XMP");
  if (xmp && xmp[0]) {
    const std::string x(xmp[0]);
    info.relative_altitude_m = XmpValue(x, "drone-dji:RelativeAltitude");
    const auto std_lon = XmpValue(x, "drone-dji:RtkStdLon"),
               std_lat = XmpValue(x, "drone-dji:RtkStdLat");
    if (std_lon && std_lat) info.gps_h_acc_m = std::max(*std_lon, *std_lat);
    if (auto h = XmpValue(x, "drone-dji:RtkStdHgt")) info.gps_v_acc_m = *h;
    const auto fy = XmpValue(x, "drone-dji:FlightYawDegree");
    const auto fp = XmpValue(x, "drone-dji:FlightPitchDegree");
    const auto fr = XmpValue(x, "drone-dji:FlightRollDegree");
    if (fy && fp && fr) info.flight = Attitude{*fy, *fp, *fr};
    const auto gy = XmpValue(x, "drone-dji:GimbalYawDegree");
    const auto gp = XmpValue(x, "drone-dji:GimbalPitchDegree");
    const auto gr = XmpValue(x, "drone-dji:GimbalRollDegree");
    const auto yaw = gy ? gy : fy;
    if (yaw && gp) info.gimbal = Attitude{*yaw, *gp, gr.value_or(0.0)};
  }
  return info;
}

std::optional<double> FocalLengthPixels(const ExifInfo& e) {
  if (e.focal_length_mm && *e.focal_length_mm > 0 && e.focal_plane_x_res &&
      *e.focal_plane_x_res > 0) {
    double unit_mm = 25.4;
    switch (e.focal_plane_unit.value_or(2)) {
      case 3:
        unit_mm = 10.0;
        break;
      case 4:
        unit_mm = 1.0;
        break;
      case 5:
        unit_mm = 0.001;
        break;
      default:
        unit_mm = 25.4;
    }
    return *e.focal_length_mm * *e.focal_plane_x_res / unit_mm;
  }
  if (e.focal_length_35mm && *e.focal_length_35mm > 0 && e.width > 0) {
    return *e.focal_length_35mm / 36.0 * std::max(e.width, e.height);
  }
  return std::nullopt;
}

}  // namespace evortho
