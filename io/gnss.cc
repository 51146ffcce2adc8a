#include "io/gnss.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <ogr_spatialref.h>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/input_checks.h"

namespace evortho {
namespace {

double OptionalColumn(const CsvTable& t, size_t row, const std::string& name) {
  if (!t.HasColumn(name)) return std::numeric_limits<double>::quiet_NaN();
  const double v = t.GetDoubleOr(row, t.Column(name), std::numeric_limits<double>::quiet_NaN());
  if (std::isfinite(v) && v < 0)
    throw Error("accuracy must be >= 0", t.path(), t.Where(row, t.Column(name)));
  return v;
}

Geodetic ReadLatLonAlt(const CsvTable& t, size_t row) {
  Geodetic g;
  g.lat_deg = t.GetDouble(row, t.Column("lat"));
  g.lon_deg = t.GetDouble(row, t.Column("lon"));
  g.alt_m = t.GetDouble(row, t.Column("alt"));
  try {
    CheckGeodetic(g, t.path());
  } catch (const Error& e) {
    throw Error(e.message(), t.path(),
                "line " + std::to_string(t.LineNumber(row)) + ", column '" + e.field() + "'");
  }
  return g;
}

GnssFile ReadTrack(const CsvTable& t) {
  GnssFile f;
  f.kind = GnssFile::Kind::kTrack;
  f.path = t.path();
  const int ct = t.Column("t");
  for (size_t r = 0; r < t.NumRows(); ++r) {
    GnssSample s;
    s.t_s = t.GetDouble(r, ct);
    s.geodetic = ReadLatLonAlt(t, r);
    s.h_acc_m = OptionalColumn(t, r, "h_acc");
    s.v_acc_m = OptionalColumn(t, r, "v_acc");
    if (!f.track.empty() && !(s.t_s > f.track.back().t_s))
      throw Error("time is not strictly increasing", t.path(), t.Where(r, ct));
    f.track.push_back(s);
  }
  if (f.track.empty()) throw Error("GNSS track has no rows", t.path());
  return f;
}

GnssFile ReadPerImage(const CsvTable& t) {
  GnssFile f;
  f.kind = GnssFile::Kind::kPerImage;
  f.path = t.path();
  const int cf = t.Column("file");
  const bool has_att = t.HasColumn("yaw") || t.HasColumn("pitch") || t.HasColumn("roll");
  for (size_t r = 0; r < t.NumRows(); ++r) {
    ImageGnss g;
    g.geodetic = ReadLatLonAlt(t, r);
    if (has_att) {
      Attitude a;
      a.yaw_deg = t.GetDouble(r, t.Column("yaw"));
      a.pitch_deg = t.GetDouble(r, t.Column("pitch"));
      a.roll_deg = t.HasColumn("roll") ? t.GetDouble(r, t.Column("roll")) : 0.0;
      g.attitude = a;
    }
    g.h_acc_m = OptionalColumn(t, r, "h_acc");
    g.v_acc_m = OptionalColumn(t, r, "v_acc");
    const std::string name = std::filesystem::path(t.GetString(r, cf)).filename().string();
    if (name.empty()) throw Error("empty file name", t.path(), t.Where(r, cf));
    if (!f.images.emplace(name, g).second)
      throw Error("file listed twice: " + name, t.path(), t.Where(r, cf));
  }
  if (f.images.empty()) throw Error("GNSS file has no rows", t.path());
  return f;
}

GnssFile ReadGeoTxt(const std::string& path, const std::string& text) {
  GnssFile f;
  f.kind = GnssFile::Kind::kGeoTxt;
  f.path = path;
  std::istringstream in(text);
  std::string line;
  std::getline(in, line);
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
  const std::string crs_line = line;
  OGRSpatialReference src;
  src.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  if (src.SetFromUserInput(line.c_str()) != OGRERR_NONE)
    throw Error("unknown CRS '" + line + "'", path, "line 1");
  OGRSpatialReference wgs84;
  wgs84.SetWellKnownGeogCS("WGS84");
  wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&src, &wgs84));
  if (!ct) throw Error("cannot transform CRS '" + line + "' to WGS84", path, "line 1");
  struct Row {
    std::string name;
    std::vector<double> v;  // x y z [yaw pitch roll [h_acc v_acc]]
    int line_no = 0;
  };
  std::vector<Row> rows;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    Row row;
    row.line_no = line_no;
    if (!(ls >> row.name) || row.name[0] == '#') continue;
    std::string tok;
    while (ls >> tok) {
      char* end = nullptr;
      const double d = std::strtod(tok.c_str(), &end);
      if (end == tok.c_str() || *end != '\0' || !std::isfinite(d))
        throw Error("not a finite number: '" + tok + "'", path, "line " + std::to_string(line_no));
      row.v.push_back(d);
    }
    if (row.v.size() < 3)
      throw Error("expected 'name x y z [yaw pitch roll [h_acc v_acc]]'", path,
                  "line " + std::to_string(line_no));
    rows.push_back(std::move(row));
  }
  if (rows.empty()) throw Error("geo.txt lists no images", path);
  // Degrees under a projected CRS would land near its false origin (the
  // equator for UTM) and pass every range check.
  std::vector<double> xs, ys;
  for (const Row& r : rows) {
    xs.push_back(r.v[0]);
    ys.push_back(r.v[1]);
  }
  if (src.IsProjected() && LooksLikeDegrees(xs, ys))
    throw Error(
        Str() << "coordinates look like degrees (x = " << xs.front() << ", y = " << ys.front()
              << ") but the CRS on line 1 ('" << crs_line
              << "') is projected, in metres: write EPSG:4326 on line 1 for longitude/latitude, or "
                 "give projected coordinates",
        path, "line " + std::to_string(rows.front().line_no));
  for (const Row& r : rows) {
    const std::vector<double>& v = r.v;
    const std::string where = "line " + std::to_string(r.line_no);
    double x = v[0], y = v[1], z = v[2];
    if (!ct->Transform(1, &x, &y, &z)) throw Error("coordinate transformation failed", path, where);
    ImageGnss g;
    g.geodetic = Geodetic{y, x, v[2]};
    CheckGeodetic(g.geodetic, path + ": " + where);
    // ODM's geo.txt writes "0 0 0" for angles it does not have; read as
    // attitudes they would be cameras looking at the horizon.
    if (v.size() >= 6 && !(v[3] == 0 && v[4] == 0 && v[5] == 0))
      g.attitude = Attitude{v[3], v[4], v[5]};
    if (v.size() >= 8) {
      g.h_acc_m = v[6];
      g.v_acc_m = v[7];
    }
    f.images[std::filesystem::path(r.name).filename().string()] = g;
  }
  return f;
}

}  // namespace

GnssFile ReadGnssFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error("cannot open GNSS file (missing or unreadable)", path);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::string first = text.substr(0, text.find('\n'));
  if (first.find(',') == std::string::npos) {
    for (const char sep : {';', '\t'})
      if (first.find(sep) != std::string::npos)
        throw Error(
            std::string("the first line is separated by '") + (sep == ';' ? ";" : "\\t") +
                "': GNSS CSV files are comma-separated (t,lat,lon,alt or file,lat,lon,alt), "
                "and a geo.txt starts with a CRS line",
            path, "line 1");
    return ReadGeoTxt(path, text);
  }
  const CsvTable t = CsvTable::Parse(text, path);
  if (t.HasColumn("t")) return ReadTrack(t);
  if (t.HasColumn("file")) return ReadPerImage(t);
  throw Error("GNSS CSV needs a 't' column (track) or a 'file' column (per image)", path, "header");
}

std::optional<GnssSample> InterpolateTrack(const std::vector<GnssSample>& track, double t_s,
                                           double tolerance_s) {
  if (track.empty()) return std::nullopt;
  if (t_s < track.front().t_s - tolerance_s || t_s > track.back().t_s + tolerance_s)
    return std::nullopt;
  if (t_s <= track.front().t_s) return track.front();
  if (t_s >= track.back().t_s) return track.back();
  auto it = std::upper_bound(track.begin(), track.end(), t_s,
                             [](double t, const GnssSample& s) { return t < s.t_s; });
  const GnssSample& b = *it;
  const GnssSample& a = *(it - 1);
  const double w = (t_s - a.t_s) / (b.t_s - a.t_s);
  GnssSample s;
  s.t_s = t_s;
  s.geodetic.lat_deg = a.geodetic.lat_deg + w * (b.geodetic.lat_deg - a.geodetic.lat_deg);
  s.geodetic.lon_deg = a.geodetic.lon_deg + w * (b.geodetic.lon_deg - a.geodetic.lon_deg);
  s.geodetic.alt_m = a.geodetic.alt_m + w * (b.geodetic.alt_m - a.geodetic.alt_m);
  s.h_acc_m = a.h_acc_m + w * (b.h_acc_m - a.h_acc_m);
  s.v_acc_m = a.v_acc_m + w * (b.v_acc_m - a.v_acc_m);
  return s;
}

}  // namespace evortho
