#include "core/geodesy.h"

#include <cmath>

#include <Eigen/Dense>

#include <GeographicLib/LocalCartesian.hpp>
#include <GeographicLib/UTMUPS.hpp>

#include "core/error.h"

namespace evortho {

std::string UtmZone::Name() const { return "UTM " + std::to_string(zone) + (north ? "N" : "S"); }

UtmZone UtmZoneFor(double lat_deg, double lon_deg) {
  UtmZone z;
  int zone = static_cast<int>(std::floor((lon_deg + 180.0) / 6.0)) + 1;
  if (zone > 60) zone = 60;
  if (zone < 1) zone = 1;
  z.zone = zone;
  z.north = lat_deg >= 0;
  return z;
}

void CheckGeodetic(const Geodetic& g, const std::string& where) {
  if (!std::isfinite(g.lat_deg) || g.lat_deg < -80 || g.lat_deg > 84)
    throw Error("latitude out of range (-80..84 deg for UTM) or NaN", where, "lat");
  if (!std::isfinite(g.lon_deg) || g.lon_deg < -180 || g.lon_deg > 180)
    throw Error("longitude out of range or NaN", where, "lon");
  if (!std::isfinite(g.alt_m) || g.alt_m < -1000 || g.alt_m > 20000)
    throw Error("altitude out of range (-1000..20000 m) or NaN", where, "alt");
}

SiteFrame::SiteFrame(const Geodetic& origin)
    : origin_(origin), utm_(UtmZoneFor(origin.lat_deg, origin.lon_deg)), valid_(true) {}

Eigen::Vector3d SiteFrame::EnuFromGeodetic(const Geodetic& g) const {
  const GeographicLib::LocalCartesian lc(origin_.lat_deg, origin_.lon_deg, origin_.alt_m);
  Eigen::Vector3d enu;
  lc.Forward(g.lat_deg, g.lon_deg, g.alt_m, enu.x(), enu.y(), enu.z());
  return enu;
}

Geodetic SiteFrame::GeodeticFromEnu(const Eigen::Vector3d& enu) const {
  const GeographicLib::LocalCartesian lc(origin_.lat_deg, origin_.lon_deg, origin_.alt_m);
  Geodetic g;
  lc.Reverse(enu.x(), enu.y(), enu.z(), g.lat_deg, g.lon_deg, g.alt_m);
  return g;
}

Eigen::Vector3d SiteFrame::UtmFromGeodetic(const Geodetic& g) const {
  int zone_out;
  bool north_out;
  double x, y, gamma, k;
  GeographicLib::UTMUPS::Forward(g.lat_deg, g.lon_deg, zone_out, north_out, x, y, gamma, k,
                                 utm_.zone);
  // Force the hemisphere of the site so northings are continuous.
  if (north_out != utm_.north) y += utm_.north ? -10000000.0 : 10000000.0;
  return Eigen::Vector3d(x, y, g.alt_m);
}

Geodetic SiteFrame::GeodeticFromUtm(const Eigen::Vector3d& utm) const {
  Geodetic g;
  GeographicLib::UTMUPS::Reverse(utm_.zone, utm_.north, utm.x(), utm.y(), g.lat_deg, g.lon_deg);
  g.alt_m = utm.z();
  return g;
}

Eigen::Vector3d SiteFrame::UtmFromEnu(const Eigen::Vector3d& enu) const {
  return UtmFromGeodetic(GeodeticFromEnu(enu));
}

Eigen::Vector3d SiteFrame::EnuFromUtm(const Eigen::Vector3d& utm) const {
  return EnuFromGeodetic(GeodeticFromUtm(utm));
}

Eigen::Matrix3d EnuFromUtmRotation(const SiteFrame& site, const Eigen::Vector3d& enu) {
  const Eigen::Vector3d utm = site.UtmFromEnu(enu);
  constexpr double kStep = 1.0;
  Eigen::Matrix3d m;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d(k) = kStep;
    m.col(k) = (site.EnuFromUtm(utm + d) - site.EnuFromUtm(utm - d)) / (2 * kStep);
  }
  // Nearest rotation (drops the UTM scale factor).
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d r = svd.matrixU() * svd.matrixV().transpose();
  if (r.determinant() < 0) r = -r;
  return r;
}

}  // namespace evortho
