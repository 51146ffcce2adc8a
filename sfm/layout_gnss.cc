// The layout of InitializePoses against GNSS (sfm/layout_internal.h): the
// robust 2D similarity to the fixes, and the anchors of the second pass.
#include <algorithm>
#include <cmath>

#include "core/statistics.h"
#include "sfm/layout_internal.h"

namespace evortho {

std::complex<double> MapLayoutToGnss(const InitializationOptions& options,
                                     const LayoutProblem& problem, Eigen::VectorXd* x_layout) {
  Eigen::VectorXd& x = *x_layout;
  const std::vector<int>& idx = problem.idx;
  const int m = problem.m;
  std::vector<double> wk(idx.size(), 1.0);
  std::complex<double> s(1, 0), tau(0, 0);
  for (int iter = 0; iter < 6; ++iter) {
    std::complex<double> zc(0, 0), gc(0, 0);
    double wsum = 0;
    for (size_t q = 0; q < idx.size(); ++q) {
      const int k = idx[q];
      const auto& g = problem.gnss[q];
      zc += wk[q] * std::complex<double>(x(4 * k + 2), x(4 * k + 3));
      gc += wk[q] * std::complex<double>(g.x(), g.y());
      wsum += wk[q];
    }
    zc /= wsum;
    gc /= wsum;
    std::complex<double> num(0, 0);
    double den = 0;
    for (size_t q = 0; q < idx.size(); ++q) {
      const int k = idx[q];
      const auto& g = problem.gnss[q];
      const std::complex<double> z = std::complex<double>(x(4 * k + 2), x(4 * k + 3)) - zc;
      num += wk[q] * std::conj(z) * (std::complex<double>(g.x(), g.y()) - gc);
      den += wk[q] * std::norm(z);
    }
    if (!(den > 0)) break;
    s = num / den;
    tau = gc - s * zc;
    std::vector<double> res;
    for (size_t q = 0; q < idx.size(); ++q) {
      const int k = idx[q];
      const auto& g = problem.gnss[q];
      res.push_back(std::abs(s * std::complex<double>(x(4 * k + 2), x(4 * k + 3)) + tau -
                             std::complex<double>(g.x(), g.y())));
    }
    const double scale = std::max(1e-6, 1.4826 * Median(res, 0));
    for (size_t q = 0; q < idx.size(); ++q) {
      const double r = res[q] / scale;
      wk[q] = r <= options.huber_k ? 1.0 : options.huber_k / r;
    }
  }
  for (int k = 0; k < m; ++k) {
    const std::complex<double> mk = s * std::complex<double>(x(4 * k), x(4 * k + 1));
    const std::complex<double> tk = s * std::complex<double>(x(4 * k + 2), x(4 * k + 3)) + tau;
    x(4 * k) = mk.real();
    x(4 * k + 1) = mk.imag();
    x(4 * k + 2) = tk.real();
    x(4 * k + 3) = tk.imag();
  }
  return s;
}

double PrepareGnssAnchors(const InitializationOptions& options,
                          const std::vector<TwoViewGeometry>& geometries, const Scene& scene,
                          const std::map<int, int>& local, const Eigen::VectorXd& x,
                          LayoutProblem* problem) {
  const int m = problem->m;
  std::vector<double> wx, wy, hs;
  for (size_t q = 0; q < problem->idx.size(); ++q) {
    const int k = problem->idx[q];
    const double a = x(4 * k), b = x(4 * k + 1), n2 = a * a + b * b;
    if (!(n2 > 0)) continue;
    const Eigen::Vector2d d = problem->gnss[q].head<2>() - x.segment<2>(4 * k + 2);
    wx.push_back((a * d.x() + b * d.y()) / n2);
    wy.push_back((-b * d.x() + a * d.y()) / n2);
    hs.push_back(std::sqrt(n2));
  }
  problem->w_nadir = Eigen::Vector2d(Median(wx, 0), Median(wy, 0));
  std::vector<double> all_h;
  for (int k = 0; k < m; ++k) all_h.push_back(x.segment<2>(4 * k).norm());
  // Height from GNSS baselines: per pair, the first layout's baseline
  // in units of the pair's height is scale-free and local, so GNSS
  // baseline / that ratio is the height even where the layout drifted.
  std::vector<double> pair_h;
  for (const auto& g : geometries) {
    auto ia = local.find(g.image_a), ib = local.find(g.image_b);
    if (ia == local.end() || ib == local.end()) continue;
    const Image& A = scene.images[g.image_a];
    const Image& B = scene.images[g.image_b];
    if (!HasGnssPosition(A) || !HasGnssPosition(B)) continue;
    const double baseline_m =
        (A.prior.position_in_world - B.prior.position_in_world).head<2>().norm();
    const double h_layout = 0.5 * (all_h[ia->second] + all_h[ib->second]);
    const double ratio =
        (x.segment<2>(4 * ia->second + 2) - x.segment<2>(4 * ib->second + 2)).norm() / h_layout;
    if (baseline_m > 3 * problem->gnss_sigma[0] && baseline_m > 0.5 && ratio > 1e-3 &&
        std::isfinite(ratio))
      pair_h.push_back(baseline_m / ratio);
  }
  const double h_med = pair_h.size() >= 3 ? Median(pair_h, 0) : Median(all_h, 0);
  problem->h_scale = h_med;
  problem->u_scale = Eigen::VectorXd::Zero(4 * m);
  problem->c_scale = 0;
  for (int k = 0; k < m; ++k) {
    if (!(all_h[k] > 0)) continue;
    problem->u_scale.segment<2>(4 * k) = x.segment<2>(4 * k) / all_h[k];
    problem->c_scale += h_med;
  }
  // Tilts move the nadir point by about height x tilt per image.
  const double floor_m = std::max(options.min_anchor_sigma_m,
                                  Median(hs, 0) * std::tan(options.anchor_tilt_deg * M_PI / 180));
  problem->anchor_sigma.clear();
  for (double sg : problem->gnss_sigma) problem->anchor_sigma.push_back(std::max(sg, floor_m));
  return floor_m;
}

}  // namespace evortho
