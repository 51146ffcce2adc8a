#include "io/input_checks.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"

namespace evortho {

std::vector<std::string> CheckCameraPositions(const std::vector<Geodetic>& positions,
                                              const PositionCheckOptions& options) {
  std::vector<std::string> problems;
  if (positions.size() < 2) return problems;
  // Local tangent frame at the first camera: distances in metres.
  const SiteFrame site(positions.front());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> enu;
  for (const Geodetic& g : positions) {
    enu.push_back(site.EnuFromGeodetic(g));
    mean += enu.back();
  }
  mean /= static_cast<double>(enu.size());
  double spread = 0;
  for (const Eigen::Vector3d& p : enu) spread = std::max(spread, (p - mean).head<2>().norm());
  if (spread < options.min_spread_m)
    problems.push_back(Str() << "all " << positions.size() << " camera positions lie within "
                             << FormatDouble(100 * spread, 3)
                             << " cm of each other horizontally: they cannot place the images "
                                "(one position repeated in every row?)");
  double lo = positions.front().alt_m, hi = lo;
  bool all_zero = true;
  for (const Geodetic& g : positions) {
    lo = std::min(lo, g.alt_m);
    hi = std::max(hi, g.alt_m);
    all_zero = all_zero && g.alt_m == 0;
  }
  if (hi - lo > options.max_altitude_span_m)
    problems.push_back(
        Str() << "camera altitudes span " << FormatDouble(hi - lo, 6) << " m ("
              << FormatDouble(lo, 6) << " to " << FormatDouble(hi, 6)
              << " m): not one survey flight (mixed altitude references or corrupt rows?)");
  if (all_zero)
    problems.push_back(
        "every camera altitude is exactly 0 m: the positions carry no altitude "
        "(give --ground-alt and altitudes, or a GNSS file with them)");
  return problems;
}

void RefuseDuplicateImageRows(const CsvTable& table, int col) {
  std::map<std::string, size_t> first_row;
  for (size_t r = 0; r < table.NumRows(); ++r) {
    const std::string name = std::filesystem::path(table.GetString(r, col)).filename().string();
    const auto [it, inserted] = first_row.emplace(name, r);
    if (!inserted)
      throw Error(Str() << "image " << name << " is listed twice (first on line "
                        << table.LineNumber(it->second) << ")",
                  table.path(), table.Where(r, col));
  }
}

bool LooksLikeDegrees(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.empty() || x.size() != y.size()) return false;
  for (size_t i = 0; i < x.size(); ++i)
    if (!(std::abs(x[i]) <= 180 && std::abs(y[i]) <= 90)) return false;
  return true;
}

}  // namespace evortho
