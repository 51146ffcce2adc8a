// GNSS inputs of the frames-folder contract (docs/formats.md):
//  a. a track CSV `t,lat,lon,alt[,h_acc,v_acc]` interpolated at frame times;
//  b. a per-image CSV `file,lat,lon,alt[,yaw,pitch,roll][,h_acc,v_acc]`;
//  c. OpenDroneMap geo.txt: first line a CRS, then
//     `name x y z [yaw pitch roll [h_acc v_acc]]`.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/attitude.h"
#include "core/geodesy.h"

namespace evortho {

struct GnssSample {
  double t_s = 0;
  Geodetic geodetic;
  double h_acc_m = std::numeric_limits<double>::quiet_NaN();
  double v_acc_m = std::numeric_limits<double>::quiet_NaN();
};

struct ImageGnss {
  Geodetic geodetic;
  std::optional<Attitude> attitude;
  double h_acc_m = std::numeric_limits<double>::quiet_NaN();
  double v_acc_m = std::numeric_limits<double>::quiet_NaN();
};

struct GnssFile {
  enum class Kind { kTrack, kPerImage, kGeoTxt };
  Kind kind = Kind::kTrack;
  std::string path;
  std::vector<GnssSample> track;            // kTrack, sorted by t
  std::map<std::string, ImageGnss> images;  // kPerImage / kGeoTxt, by file name
};

// Reads any of the three forms, detected from the header / first line.
// Throws evortho::Error naming file, line and column on bad input (missing
// columns, NaN, out-of-range coordinates, non-increasing time, unknown CRS).
GnssFile ReadGnssFile(const std::string& path);

// Linear interpolation of a track at t_s (lat/lon/alt and accuracies).
// Empty when t_s lies outside [first, last] by more than `tolerance_s`.
std::optional<GnssSample> InterpolateTrack(const std::vector<GnssSample>& track, double t_s,
                                           double tolerance_s = 1e-6);

}  // namespace evortho
