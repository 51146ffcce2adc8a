#include "sfm/datum_uncertainty.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "core/logging.h"

namespace evortho {

const char* DatumCheckName(DatumCheck check) {
  switch (check) {
    case DatumCheck::kGood: return "good";
    case DatumCheck::kOrange: return "orange";
    case DatumCheck::kRed: return "red";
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

std::string DatumUncertainty::BriefReport() const {
  if (!valid) return "datum uncertainty: not estimated";
  return Str() << "datum from GNSS (" << gnss_source << ", " << fixes << " fixes, " << bias_periods
               << " bias periods): scale +-" << 100 * scale_sigma << " %, position +-" << horizontal_sigma_m
               << " m, height +-" << height_sigma_m << " m, ground height +-" << ground_height_sigma_m
               << " m, 95 % horizontal at the edge " << horizontal_95_m << " m (" << DatumCheckName(check) << ")";
}

namespace {

struct Fix {
  Eigen::Vector3d p;
  double height_above_ground_m;
  int period;
};

}  // namespace

DatumUncertainty EstimateDatumUncertainty(const DatumUncertaintyOptions& options,
                                          const BundleAdjustmentOptions& ba, const Scene& scene,
                                          const std::vector<char>& registered, const std::string& gnss_source) {
  DatumUncertainty u;
  u.gnss_source = gnss_source;
  std::vector<Fix> fixes;
  double t0 = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < scene.images.size(); ++i)
    if (registered[i] && scene.images[i].prior.valid && std::isfinite(scene.images[i].t_s))
      t0 = std::min(t0, scene.images[i].t_s);
  Eigen::Vector3d sigma_sum = Eigen::Vector3d::Zero();
  const bool biased = ba.gnss_bias_knot_s > 0;
  for (size_t i = 0; i < scene.images.size(); ++i) {
    const Image& im = scene.images[i];
    if (!registered[i] || !im.prior.valid || !im.prior.position_in_world.allFinite()) continue;
    const int period = biased && std::isfinite(im.t_s) && std::isfinite(t0)
                           ? static_cast<int>(std::floor((im.t_s - t0) / ba.gnss_bias_tau_s))
                           : 0;
    const double ground = scene.ground_up_m ? *scene.ground_up_m : std::numeric_limits<double>::quiet_NaN();
    fixes.push_back({im.prior.position_in_world, CenterInWorld(im.cam_from_world).z() - ground, period});
    sigma_sum += GnssSigma(ba, im.prior);
  }
  if (fixes.size() < 3) return u;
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
  std::map<int, Eigen::Vector2d> d_period;
  std::map<int, double> n_period;
  std::vector<double> heights;
  for (const Fix& x : fixes) {
    const Eigen::Vector2d d = x.p.head<2>() - centroid;
    big_d += d.squaredNorm();
    r_max = std::max(r_max, d.norm());
    d_period[x.period] += d;
    n_period[x.period] += 1;
    if (std::isfinite(x.height_above_ground_m)) heights.push_back(x.height_above_ground_m);
  }
  if (!(big_d > 0)) return u;
  double sum_dj = 0, sum_nj = 0;
  for (const auto& [j, dj] : d_period) sum_dj += dj.squaredNorm();
  for (const auto& [j, nj] : n_period) sum_nj += nj * nj;
  u.fixes = static_cast<int>(fixes.size());
  u.bias_periods = static_cast<int>(d_period.size());
  const double wh2 = u.sigma_white_h_m * u.sigma_white_h_m, bh2 = u.sigma_bias_h_m * u.sigma_bias_h_m;
  const double wv2 = u.sigma_white_v_m * u.sigma_white_v_m, bv2 = u.sigma_bias_v_m * u.sigma_bias_v_m;
  u.scale_sigma = std::sqrt(wh2 / big_d + bh2 * sum_dj / (big_d * big_d));
  u.horizontal_sigma_m = std::sqrt(wh2 / n + bh2 * sum_nj / (n * n));
  u.height_sigma_m = std::sqrt(wv2 / n + bv2 * sum_nj / (n * n));
  double h_agl = 0;
  if (!heights.empty()) {
    std::nth_element(heights.begin(), heights.begin() + heights.size() / 2, heights.end());
    h_agl = heights[heights.size() / 2];
  }
  u.ground_height_sigma_m = std::hypot(u.height_sigma_m, u.scale_sigma * h_agl);
  u.edge_horizontal_sigma_m = std::hypot(u.horizontal_sigma_m, u.scale_sigma * r_max);
  u.horizontal_95_m = 2.448 * u.edge_horizontal_sigma_m;
  u.check = u.scale_sigma > options.red_scale_sigma      ? DatumCheck::kRed
            : u.scale_sigma > options.orange_scale_sigma ? DatumCheck::kOrange
                                                         : DatumCheck::kGood;
  if (u.check != DatumCheck::kGood) {
    u.advice = Str() << "the GNSS (" << gnss_source << ", " << u.sigma_white_h_m << " m white, " << u.sigma_bias_h_m
                     << " m bias) fixes the scale only to " << 100 * u.scale_sigma
                     << " %: fly longer lines or a wider block, use RTK/PPK positions, ground control points "
                        "(--gcp), or a range finder";
  }
  u.valid = true;
  return u;
}

}  // namespace evortho
