// Ground control points in OpenDroneMap's gcp_list.txt format
// (docs.opendronemap.org, "Ground Control Points"):
//   line 1: the projection of the coordinates: "EPSG:32614", a PROJ string
//           ("+proj=utm +zone=14 +datum=WGS84"), WKT, or "WGS84 UTM 14N";
//   then one row per observation: geo_x geo_y geo_z im_x im_y image_name
//           [gcp_name [extra fields...]]
// im_x, im_y are pixels from the image's top-left corner (the first pixel's
// centre is (0.5, 0.5)). Rows of one point share gcp_name, or, without a
// name, the same coordinates. '#' starts a comment line.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/geodesy.h"

namespace evortho {

struct GcpObservation {
  std::string gcp_name;    // given, else "x y z" of the row
  std::string image_name;  // as written (matched against file names)
  Eigen::Vector2d pixel_from_corner = Eigen::Vector2d::Zero();
  Geodetic geodetic;  // WGS84; height as given (ellipsoidal if the CRS is)
  int line = 0;
};

struct GcpFile {
  std::string path;
  std::string crs;  // line 1 as written
  std::vector<GcpObservation> observations;
  // Distinct point names in order of first appearance.
  std::vector<std::string> PointNames() const;
};

// Throws evortho::Error naming the file and line for a missing/empty file,
// an unknown projection, rows with fewer than 6 fields, non-numeric or
// non-finite coordinates, negative pixels, or coordinates outside WGS84.
GcpFile ReadGcpFile(const std::string& path);

}  // namespace evortho
