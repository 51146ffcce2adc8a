// Order statistics shared by the stages (robust summaries of residuals,
// heights, gains).
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace evortho {

// Nearest-rank quantile: the element of rank round(q * (n - 1)) (q in
// [0, 1]); for q = 0.5 the upper middle element. `empty_value` when there
// are no values.
inline double Quantile(std::vector<double> values, double q,
                       double empty_value = std::numeric_limits<double>::quiet_NaN()) {
  if (values.empty()) return empty_value;
  const size_t k = std::min(values.size() - 1,
                            static_cast<size_t>(std::floor(q * double(values.size() - 1) + 0.5)));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

// Median as the upper middle element (no averaging), `empty_value` when empty.
inline double Median(std::vector<double> values,
                     double empty_value = std::numeric_limits<double>::quiet_NaN()) {
  if (values.empty()) return empty_value;
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// Root mean square, `empty_value` when empty.
inline double Rms(const std::vector<double>& values, double empty_value = 0) {
  if (values.empty()) return empty_value;
  double s = 0;
  for (double x : values) s += x * x;
  return std::sqrt(s / double(values.size()));
}

}  // namespace evortho
