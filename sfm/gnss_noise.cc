#include "sfm/gnss_noise.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <Eigen/Dense>

#include "core/logging.h"

namespace evortho {

bool GnssNoiseOptions::Check(std::string* error) const {
  if (window < 5 || window % 2 == 0) {
    *error = "GNSS noise window must be odd and >= 5";
    return false;
  }
  if (min_fits < 1 || !(floor_m >= 0)) {
    *error = "GNSS noise min_fits must be >= 1 and floor_m >= 0";
    return false;
  }
  return true;
}

std::string GnssNoiseEstimate::BriefReport() const {
  if (!valid) return "GNSS noise: not estimated";
  return Str() << "GNSS noise from the track: " << sigma_h_m << " m horizontal, " << sigma_v_m
               << " m vertical (1 sigma, " << fits << " local fits)";
}

namespace {

double Median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

GnssNoiseEstimate EstimateGnssNoise(const GnssNoiseOptions& options, const Scene& scene) {
  GnssNoiseEstimate est;
  struct Fix {
    double t;
    Eigen::Vector3d p;
  };
  std::vector<Fix> fixes;
  bool timed = true;
  for (const Image& im : scene.images) {
    if (!im.prior.valid || !im.prior.position_in_world.allFinite()) continue;
    ++est.images_with_gnss;
    if (im.prior.sigma_m.allFinite()) ++est.images_with_claimed_accuracy;
    timed &= std::isfinite(im.t_s);
    fixes.push_back({im.t_s, im.prior.position_in_world});
  }
  // Without times the images' order stands in for time.
  if (timed) {
    std::stable_sort(fixes.begin(), fixes.end(),
                     [](const Fix& a, const Fix& b) { return a.t < b.t; });
  } else {
    for (size_t i = 0; i < fixes.size(); ++i) fixes[i].t = static_cast<double>(i);
  }
  const int w = options.window, h = w / 2;
  if (static_cast<int>(fixes.size()) < w) return est;
  // Centre residual of a least-squares quadratic: r = (1 - H_cc) e in
  // expectation, so its spread is sigma sqrt(1 - H_cc).
  std::vector<double> res_h, res_v;
  double leverage_sum = 0;
  for (size_t c = h; c + h < fixes.size(); ++c) {
    Eigen::MatrixXd a(w, 3);
    const double t0 = fixes[c].t;
    double span = fixes[c + h].t - fixes[c - h].t;
    if (!(span > 0)) continue;
    for (int k = 0; k < w; ++k) {
      const double u = (fixes[c - h + k].t - t0) / span;
      a.row(k) << 1, u, u * u;
    }
    const Eigen::MatrixXd pinv = (a.transpose() * a).ldlt().solve(a.transpose());
    const Eigen::MatrixXd hat = a * pinv;
    const double leverage = hat(h, h);
    if (!(leverage < 0.95)) continue;
    for (int axis = 0; axis < 3; ++axis) {
      Eigen::VectorXd y(w);
      for (int k = 0; k < w; ++k) y(k) = fixes[c - h + k].p(axis);
      const double r = y(h) - (hat.row(h) * y)(0);
      (axis < 2 ? res_h : res_v).push_back(std::abs(r));
    }
    leverage_sum += leverage;
    ++est.fits;
  }
  if (est.fits < options.min_fits) return est;
  const double correction = 1.4826 / std::sqrt(1 - leverage_sum / est.fits);
  est.sigma_h_m = std::max(options.floor_m, correction * Median(res_h));
  est.sigma_v_m = std::max(options.floor_m, correction * Median(res_v));
  est.valid = true;
  return est;
}

}  // namespace evortho
