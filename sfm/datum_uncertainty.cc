#include "sfm/datum_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>

#include "core/logging.h"

namespace evortho {

const char* DatumCheckName(DatumCheck check) {
  switch (check) {
    case DatumCheck::kGood:
      return "good";
    case DatumCheck::kOrange:
      return "orange";
    case DatumCheck::kRed:
      return "red";
  }
  return "?";
}

bool DatumUncertaintyOptions::Check(std::string* error) const {
  if (!(orange_scale_sigma > 0 && red_scale_sigma >= orange_scale_sigma)) {
    *error = "datum check thresholds must satisfy 0 < orange <= red";
    return false;
  }
  return true;
}

namespace {
// "0.0677 %": three significant digits.
std::string Percent(double fraction) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g %%", 100 * fraction);
  return buf;
}
}  // namespace

std::string DatumUncertainty::ScaleSourcesBrief() const {
  std::string sources = "GNSS " + Percent(scale_sigma_gnss);
  if (scale_sigma_range > 0) sources += ", range finder " + Percent(scale_sigma_range);
  if (scale_sigma_relative_altitude > 0)
    sources += ", relative altitude " + Percent(scale_sigma_relative_altitude);
  if (scale_sigma_ground_height > 0)
    sources += ", ground height " + Percent(scale_sigma_ground_height);
  return sources;
}

std::string DatumUncertainty::BriefReport() const {
  if (!valid) return "datum uncertainty: not estimated";
  return Str() << "datum (GNSS " << gnss_source << ", " << fixes << " fixes, " << bias_periods
               << " bias periods): scale +-" << 100 * scale_sigma << " % (" << ScaleSourcesBrief()
               << "), position +-" << horizontal_sigma_m << " m, height +-" << height_sigma_m
               << " m, ground height +-" << ground_height_sigma_m
               << " m, 95 % horizontal at the edge " << horizontal_95_m << " m ("
               << DatumCheckName(check) << ")";
}

namespace {

struct Fix {
  Eigen::Vector3d p;
  double height_above_ground_m;
  double t_s;  // NaN = unknown
};

// Correlation of the GNSS bias between two fixes: first-order Gauss-Markov
// in time; without times, one bias for the whole flight.
double BiasCorrelation(const Fix& a, const Fix& b, double tau_s) {
  if (!std::isfinite(a.t_s) || !std::isfinite(b.t_s)) return 1.0;
  return std::exp(-std::abs(a.t_s - b.t_s) / tau_s);
}

}  // namespace

DatumUncertainty EstimateDatumUncertainty(const DatumUncertaintyOptions& options,
                                          const BundleAdjustmentOptions& ba, const Scene& scene,
                                          const std::vector<char>& registered,
                                          const std::string& gnss_source) {
  DatumUncertainty u;
  u.gnss_source = gnss_source;
  std::vector<Fix> fixes;
  Eigen::Vector3d sigma_sum = Eigen::Vector3d::Zero();
  const bool biased = ba.gnss_bias_knot_s > 0;
  const double ground =
      scene.ground_up_m ? *scene.ground_up_m : std::numeric_limits<double>::quiet_NaN();
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (!registered[i] || !im.prior.valid || !im.prior.position_in_world.allFinite()) continue;
    fixes.push_back(
        {im.prior.position_in_world, CenterInWorld(im.cam_from_world).z() - ground, im.t_s});
    sigma_sum += GnssSigma(ba, im.prior);
  }
  if (fixes.size() < 3) return u;
  // Range readings of the registered images: each gives the scale to s / d.
  double range_info = 0;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (!registered[i] || !ba.use_range_prior || !im.HasRange() || !(im.range_sigma_m > 0))
      continue;
    range_info += std::pow(im.range_m / im.range_sigma_m, 2);
    ++u.ranged_images;
  }
  int relative = 0;
  for (size_t i = 0; i < scene.images.size(); ++i)
    relative +=
        registered[i] && ba.use_relative_altitude && scene.images[i].prior.relative_altitude_m ? 1
                                                                                               : 0;
  const double n = static_cast<double>(fixes.size());
  const Eigen::Vector3d sigma = sigma_sum / n;
  const double f = biased ? ba.gnss_bias_fraction : 0.0;
  const double white = GnssWhiteFraction(ba);
  u.sigma_white_h_m = white * 0.5 * (sigma.x() + sigma.y());
  u.sigma_bias_h_m = f * 0.5 * (sigma.x() + sigma.y());
  u.sigma_white_v_m = white * sigma.z();
  u.sigma_bias_v_m = f * sigma.z();
  Eigen::Vector2d centroid = Eigen::Vector2d::Zero();
  for (const Fix& x : fixes) centroid += x.p.head<2>();
  centroid /= n;
  double big_d = 0, r_max = 0;
  std::vector<double> heights;
  std::vector<Eigen::Vector2d> d(fixes.size());
  double t_min = std::numeric_limits<double>::infinity(), t_max = -t_min;
  for (size_t i = 0; i < fixes.size(); ++i) {
    d[i] = fixes[i].p.head<2>() - centroid;
    big_d += d[i].squaredNorm();
    r_max = std::max(r_max, d[i].norm());
    if (std::isfinite(fixes[i].height_above_ground_m))
      heights.push_back(fixes[i].height_above_ground_m);
    if (std::isfinite(fixes[i].t_s)) {
      t_min = std::min(t_min, fixes[i].t_s);
      t_max = std::max(t_max, fixes[i].t_s);
    }
  }
  if (!(big_d > 0)) return u;
  // Least-squares scale and shift of the fixes against the block, under
  // white noise + the correlated bias: var = w' C w for their weights w.
  // Over 3000 fixes every k-th pair stands for its neighbours.
  const size_t step = 1 + fixes.size() / 3000;
  double scale_white = 0, scale_bias = 0, shift_bias = 0;
  for (size_t i = 0; i < fixes.size(); i += step) {
    scale_white += d[i].squaredNorm();
    if (!biased) continue;
    for (size_t j = 0; j < fixes.size(); j += step) {
      const double rho = BiasCorrelation(fixes[i], fixes[j], ba.gnss_bias_tau_s);
      scale_bias += d[i].dot(d[j]) * rho;
      shift_bias += rho;
    }
  }
  const double k = static_cast<double>(step);
  scale_white *= k;
  scale_bias *= k * k;
  shift_bias *= k * k;
  u.fixes = static_cast<int>(fixes.size());
  u.bias_periods = std::isfinite(t_min) && biased
                       ? 1 + static_cast<int>(std::floor((t_max - t_min) / ba.gnss_bias_tau_s))
                       : 1;
  const double wh2 = u.sigma_white_h_m * u.sigma_white_h_m,
               bh2 = u.sigma_bias_h_m * u.sigma_bias_h_m;
  const double wv2 = u.sigma_white_v_m * u.sigma_white_v_m,
               bv2 = u.sigma_bias_v_m * u.sigma_bias_v_m;
  u.scale_sigma_gnss = std::sqrt(wh2 * scale_white + bh2 * scale_bias) / big_d;
  u.horizontal_sigma_m = std::sqrt(wh2 / n + bh2 * shift_bias / (n * n));
  u.height_sigma_m = std::sqrt(wv2 / n + bv2 * shift_bias / (n * n));
  double h_agl = 0;
  if (!heights.empty()) {
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
    h_agl = heights[heights.size() / 2];
  }
  double info = 1 / (u.scale_sigma_gnss * u.scale_sigma_gnss);
  if (range_info > 0) {
    u.scale_sigma_range = 1 / std::sqrt(range_info);
    info += range_info;
  }
  if (relative > 0 && h_agl > 0) {
    u.scale_sigma_relative_altitude =
        std::hypot(ba.relative_altitude_offset_sigma_m,
                   ba.relative_altitude_sigma_m / std::sqrt(double(relative))) /
        h_agl;
    info += 1 / std::pow(u.scale_sigma_relative_altitude, 2);
  }
  if (ba.ground_up_m && h_agl > 0) {
    // Camera heights from the GNSS datum minus the given ground.
    u.scale_sigma_ground_height = std::hypot(u.height_sigma_m, ba.ground_up_sigma_m) / h_agl;
    info += 1 / std::pow(u.scale_sigma_ground_height, 2);
  }
  u.scale_sigma = 1 / std::sqrt(info);
  u.ground_height_sigma_m = std::hypot(u.height_sigma_m, u.scale_sigma * h_agl);
  if (ba.ground_up_m)
    u.ground_height_sigma_m = 1 / std::sqrt(1 / std::pow(u.ground_height_sigma_m, 2) +
                                            1 / std::pow(ba.ground_up_sigma_m, 2));
  u.edge_horizontal_sigma_m = std::hypot(u.horizontal_sigma_m, u.scale_sigma * r_max);
  u.horizontal_95_m = 2.448 * u.edge_horizontal_sigma_m;
  u.check = u.scale_sigma > options.red_scale_sigma      ? DatumCheck::kRed
            : u.scale_sigma > options.orange_scale_sigma ? DatumCheck::kOrange
                                                         : DatumCheck::kGood;
  if (u.check != DatumCheck::kGood) {
    u.advice =
        Str()
        << "the GNSS (" << gnss_source << ", " << u.sigma_white_h_m << " m white, "
        << u.sigma_bias_h_m << " m bias) fixes the scale only to " << 100 * u.scale_sigma
        << " %: fly longer lines or a wider block, use RTK/PPK positions, ground control points "
           "(--gcp), a range finder (prepare writes its readings), --flight-height or --ground-alt";
  }
  u.valid = true;
  return u;
}

}  // namespace evortho
