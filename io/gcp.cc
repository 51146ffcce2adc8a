#include "io/gcp.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <regex>
#include <sstream>

#include <ogr_spatialref.h>

#include "core/error.h"

namespace evortho {
namespace {

// "WGS84 UTM 32N" (ODM's short form) -> "EPSG:32632"; other text unchanged.
std::string NormaliseProjection(const std::string& line) {
  static const std::regex utm(R"(^\s*WGS\s*84\s+UTM\s+(\d{1,2})\s*([NnSs])\s*$)");
  std::smatch m;
  if (std::regex_match(line, m, utm)) {
    const int zone = std::stoi(m[1]);
    if (zone >= 1 && zone <= 60) {
      const bool north = m[2] == "N" || m[2] == "n";
      return "EPSG:" + std::to_string((north ? 32600 : 32700) + zone);
    }
  }
  return line;
}

double Number(const std::string& tok, const std::string& path, int line, const char* what) {
  char* end = nullptr;
  const double d = std::strtod(tok.c_str(), &end);
  if (end == tok.c_str() || *end != '\0' || !std::isfinite(d)) {
    throw Error(std::string("not a finite number for ") + what + ": '" + tok + "'", path,
                "line " + std::to_string(line));
  }
  return d;
}

}  // namespace

std::vector<std::string> GcpFile::PointNames() const {
  std::vector<std::string> names;
  for (const GcpObservation& o : observations)
    if (std::find(names.begin(), names.end(), o.gcp_name) == names.end())
      names.push_back(o.gcp_name);
  return names;
}

GcpFile ReadGcpFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot open ground control point file", path);
  GcpFile f;
  f.path = path;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t'))
      line.pop_back();
    if (!line.empty() && line[0] != '#') break;
  }
  if (line.empty())
    throw Error("empty ground control point file (line 1 must name the projection)", path);
  f.crs = line;
  OGRSpatialReference src;
  src.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  if (src.SetFromUserInput(NormaliseProjection(line).c_str()) != OGRERR_NONE)
    throw Error("unknown projection '" + line + "'", path, "line " + std::to_string(line_no));
  OGRSpatialReference wgs84;
  wgs84.SetWellKnownGeogCS("WGS84");
  wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&src, &wgs84));
  if (!ct) throw Error("cannot transform projection '" + line + "' to WGS84", path, "line 1");
  while (std::getline(in, line)) {
    ++line_no;
    std::istringstream ls(line);
    std::vector<std::string> tok;
    for (std::string t; ls >> t;) tok.push_back(t);
    if (tok.empty() || tok[0][0] == '#') continue;
    const std::string where = "line " + std::to_string(line_no);
    if (tok.size() < 6)
      throw Error("expected 'geo_x geo_y geo_z im_x im_y image_name [gcp_name]'", path, where);
    GcpObservation o;
    o.line = line_no;
    double x = Number(tok[0], path, line_no, "geo_x"), y = Number(tok[1], path, line_no, "geo_y");
    double z = Number(tok[2], path, line_no, "geo_z");
    const double z_given = z;
    o.pixel_from_corner = {Number(tok[3], path, line_no, "im_x"),
                           Number(tok[4], path, line_no, "im_y")};
    if (o.pixel_from_corner.x() < 0 || o.pixel_from_corner.y() < 0)
      throw Error("negative pixel coordinates", path, where);
    o.image_name = tok[5];
    o.gcp_name = tok.size() >= 7 ? tok[6] : tok[0] + " " + tok[1] + " " + tok[2];
    if (!ct->Transform(1, &x, &y, &z)) throw Error("coordinate transformation failed", path, where);
    o.geodetic = Geodetic{y, x, z_given};
    if (!(std::abs(o.geodetic.lat_deg) <= 90 && std::abs(o.geodetic.lon_deg) <= 180))
      throw Error("coordinates outside WGS84 after the projection", path, where);
    f.observations.push_back(o);
  }
  if (f.observations.empty()) throw Error("no ground control point rows", path);
  return f;
}

}  // namespace evortho
