// Geodesy with GeographicLib. Computation happens in a local ENU frame at the
// site ("world"); the output CRS is the UTM zone of the site centre.
#pragma once

#include <string>

#include <Eigen/Core>

namespace evortho {

struct Geodetic {
  double lat_deg = 0;
  double lon_deg = 0;
  double alt_m = 0;  // height as given by the source (WGS84 or MSL)
};

struct UtmZone {
  int zone = 0;       // 1..60
  bool north = true;  // hemisphere
  int Epsg() const { return (north ? 32600 : 32700) + zone; }
  std::string Name() const;  // "UTM 14N"
};

// The UTM zone containing (lat, lon), standard zones (no Norway/Svalbard
// exceptions, so that the EPSG code is the plain 326xx/327xx).
UtmZone UtmZoneFor(double lat_deg, double lon_deg);

// Validates a geodetic coordinate; throws evortho::Error naming `where`.
void CheckGeodetic(const Geodetic& g, const std::string& where);

// The site frame: local ENU (east, north, up, metres) at an origin, plus
// exact conversions to and from the UTM zone of the origin.
class SiteFrame {
 public:
  SiteFrame() = default;
  explicit SiteFrame(const Geodetic& origin);

  const Geodetic& origin() const { return origin_; }
  const UtmZone& utm() const { return utm_; }
  bool valid() const { return valid_; }

  Eigen::Vector3d EnuFromGeodetic(const Geodetic& g) const;
  Geodetic GeodeticFromEnu(const Eigen::Vector3d& enu) const;
  // UTM easting, northing (m) and the same height as ENU up + origin alt.
  Eigen::Vector3d UtmFromEnu(const Eigen::Vector3d& enu) const;
  Eigen::Vector3d EnuFromUtm(const Eigen::Vector3d& utm) const;
  Eigen::Vector3d UtmFromGeodetic(const Geodetic& g) const;
  Geodetic GeodeticFromUtm(const Eigen::Vector3d& utm) const;

 private:
  Geodetic origin_;
  UtmZone utm_;
  bool valid_ = false;
};

// Rotation from the UTM grid axes to the local ENU axes at a point given in
// ENU (meridian convergence, m), orthonormalised.
Eigen::Matrix3d EnuFromUtmRotation(const SiteFrame& site, const Eigen::Vector3d& enu);

}  // namespace evortho
