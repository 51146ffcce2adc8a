#include "core/geodesy.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include <ogr_spatialref.h>

#include "core/error.h"

namespace evortho {
namespace {

TEST(Geodesy, UtmZoneAndEpsg) {
  EXPECT_EQ(UtmZoneFor(30.17, -98.09).zone, 14);  // Texas (caliterra)
  EXPECT_EQ(UtmZoneFor(30.17, -98.09).Epsg(), 32614);
  EXPECT_EQ(UtmZoneFor(39.95, -75.19).Epsg(), 32618);  // Philadelphia
  EXPECT_EQ(UtmZoneFor(-33.9, 151.2).Epsg(), 32756);   // Sydney
  EXPECT_EQ(UtmZoneFor(0.0, 3.0).zone, 31);
}

TEST(Geodesy, CentralMeridianOnEquatorIsFalseEasting) {
  SiteFrame site(Geodetic{0.0, 3.0, 0.0});
  const Eigen::Vector3d utm = site.UtmFromGeodetic(Geodetic{0.0, 3.0, 12.0});
  EXPECT_NEAR(utm.x(), 500000.0, 1e-6);
  EXPECT_NEAR(utm.y(), 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(utm.z(), 12.0);
}

// Independent check against PROJ (through GDAL's OGR).
TEST(Geodesy, UtmMatchesProj) {
  SiteFrame site(Geodetic{30.171, -98.09, 300});
  OGRSpatialReference wgs, utm;
  wgs.importFromEPSG(4326);
  utm.importFromEPSG(site.utm().Epsg());
  wgs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  utm.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&wgs, &utm));
  ASSERT_TRUE(ct);
  for (double dlat : {-0.01, 0.0, 0.013})
    for (double dlon : {-0.02, 0.0, 0.007}) {
      double x = -98.09 + dlon, y = 30.171 + dlat;
      ASSERT_TRUE(ct->Transform(1, &x, &y));
      const Eigen::Vector3d mine = site.UtmFromGeodetic(Geodetic{30.171 + dlat, -98.09 + dlon, 0});
      EXPECT_NEAR(mine.x(), x, 1e-3);
      EXPECT_NEAR(mine.y(), y, 1e-3);
    }
}

// A small step north: ENU north equals the meridian radius of curvature times
// the latitude step (closed form, WGS84).
TEST(Geodesy, EnuNorthStepMatchesMeridianRadius) {
  const double lat = 45.0, a = 6378137.0, f = 1 / 298.257223563;
  const double e2 = f * (2 - f);
  const double s = std::sin(lat * M_PI / 180);
  const double M = a * (1 - e2) / std::pow(1 - e2 * s * s, 1.5);
  SiteFrame site(Geodetic{lat, 10.0, 100.0});
  const double dlat = 1e-4;  // ~11 m
  const Eigen::Vector3d enu = site.EnuFromGeodetic(Geodetic{lat + dlat, 10.0, 100.0});
  EXPECT_NEAR(enu.x(), 0.0, 1e-6);
  // The ellipsoid point is 100 m up: radius M + h.
  EXPECT_NEAR(enu.y(), (M + 100.0) * dlat * M_PI / 180, 2e-5);
  EXPECT_NEAR(enu.z(), 0.0, 1e-4);
}

TEST(Geodesy, RoundTrips) {
  SiteFrame site(Geodetic{39.95, -75.19, 20.0});
  const Eigen::Vector3d enu(123.4, -567.8, 42.0);
  const Geodetic g = site.GeodeticFromEnu(enu);
  EXPECT_LT((site.EnuFromGeodetic(g) - enu).norm(), 1e-6);
  const Eigen::Vector3d utm = site.UtmFromEnu(enu);
  EXPECT_LT((site.EnuFromUtm(utm) - enu).norm(), 1e-6);
}

TEST(Geodesy, SouthernSiteKeepsItsHemisphere) {
  SiteFrame site(Geodetic{-0.001, 30.0, 0});
  EXPECT_FALSE(site.utm().north);
  // A point just north of the equator is still expressed in the south zone.
  const Eigen::Vector3d utm = site.UtmFromGeodetic(Geodetic{0.001, 30.0, 0});
  EXPECT_GT(utm.y(), 10000000.0);
  EXPECT_NEAR(site.GeodeticFromUtm(utm).lat_deg, 0.001, 1e-9);
}

TEST(Geodesy, RejectsOutOfRange) {
  EXPECT_THROW(CheckGeodetic(Geodetic{91, 0, 0}, "x.csv"), Error);
  EXPECT_THROW(CheckGeodetic(Geodetic{10, std::nan(""), 0}, "x.csv"), Error);
  EXPECT_THROW(CheckGeodetic(Geodetic{10, 10, 1e6}, "x.csv"), Error);
  EXPECT_NO_THROW(CheckGeodetic(Geodetic{10, 10, 100}, "x.csv"));
}

}  // namespace
}  // namespace evortho
