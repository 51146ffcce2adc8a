// Plausibility checks on inputs as a whole, beyond what each row's parser
// can see: camera positions that cannot georeference anything (all within a
// few cm, altitudes from mixed references), rows listing one image twice.
#pragma once

#include <string>
#include <vector>

#include "core/geodesy.h"

namespace evortho {

class CsvTable;

struct PositionCheckOptions {
  // All cameras within this distance of their mean position (m): the file
  // repeats one position (or holds degrees read as metres).
  double min_spread_m = 0.05;
  // Camera altitudes spanning more than this (m): mixed altitude references
  // or corrupt rows, not one survey flight.
  double max_altitude_span_m = 1500;
};

// Problems of the camera positions as a whole, one message each (empty when
// plausible). The caller warns, or refuses under --strict.
std::vector<std::string> CheckCameraPositions(const std::vector<Geodetic>& positions,
                                              const PositionCheckOptions& options = {});

// Throws evortho::Error (file, line and column) when column `col` of `table`
// names the same image twice (compared by file name, as the folder lists it).
void RefuseDuplicateImageRows(const CsvTable& table, int col);

// True when every (x, y) pair lies within [-180, 180] x [-90, 90]: degrees,
// not the metres of a projected CRS.
bool LooksLikeDegrees(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace evortho
