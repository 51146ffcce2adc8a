// The linear layout of InitializePoses solved by iteratively reweighted
// least squares (sfm/layout_internal.h).
#include <algorithm>
#include <cmath>

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include "core/statistics.h"
#include "sfm/layout_internal.h"

namespace evortho {

std::vector<double> LayoutResiduals(const LayoutProblem& problem, const Eigen::VectorXd& x) {
  const std::vector<LayoutMatch>& matches = problem.matches;
  std::vector<double> res(matches.size());
  for (size_t k = 0; k < matches.size(); ++k) {
    const auto& mt = matches[k];
    auto ground = [&](int i, const Eigen::Vector2d& w) {
      const double a = x(4 * i), b = x(4 * i + 1);
      return Eigen::Vector2d(a * w.x() - b * w.y() + x(4 * i + 2),
                             b * w.x() + a * w.y() + x(4 * i + 3));
    };
    res[k] = (ground(mt.a, mt.wa) - ground(mt.b, mt.wb)).norm();
  }
  return res;
}

void SolveLayoutIrls(const InitializationOptions& options, const LayoutProblem& problem,
                     int iterations, bool anchored, LayoutState* state) {
  const int m = problem.m;
  const std::vector<LayoutMatch>& matches = problem.matches;
  const size_t num_pairs = problem.pair_size.size();
  Eigen::VectorXd& x = state->x;
  std::vector<double>& weights = state->weights;
  double& sigma = state->sigma;
  for (int iter = 0; iter < iterations; ++iter) {
    std::vector<Eigen::Triplet<double>> trip;
    Eigen::VectorXd rhs = Eigen::VectorXd::Zero(4 * m);
    trip.reserve(matches.size() * 64 + 16 * m);
    auto add_block = [&](int r0, int c0, const Eigen::Matrix4d& blk) {
      for (int r = 0; r < 4; ++r)
        for (int cc = 0; cc < 4; ++cc)
          if (blk(r, cc) != 0) trip.emplace_back(r0 + r, c0 + cc, blk(r, cc));
    };
    for (size_t k = 0; k < matches.size(); ++k) {
      if (weights[k] <= 0) continue;
      const auto& mt = matches[k];
      Eigen::Matrix<double, 2, 4> Aa, Ab;
      Aa << mt.wa.x(), -mt.wa.y(), 1, 0, mt.wa.y(), mt.wa.x(), 0, 1;
      Ab << mt.wb.x(), -mt.wb.y(), 1, 0, mt.wb.y(), mt.wb.x(), 0, 1;
      // Anchored: each pair weighs as one match (its matches share the
      // errors of the planar model), else the matches outweigh the
      // anchors and the layout shrinks towards its centre.
      const double w = weights[k] / (sigma * sigma) / (anchored ? problem.pair_size[mt.pair] : 1);
      add_block(4 * mt.a, 4 * mt.a, w * Aa.transpose() * Aa);
      add_block(4 * mt.b, 4 * mt.b, w * Ab.transpose() * Ab);
      add_block(4 * mt.a, 4 * mt.b, -w * Aa.transpose() * Ab);
      add_block(4 * mt.b, 4 * mt.a, -w * Ab.transpose() * Aa);
    }
    for (int k = 0; k < m; ++k)  // tiny Tikhonov term: isolated unknowns
      for (int d = 0; d < 4; ++d) trip.emplace_back(4 * k + d, 4 * k + d, 1e-9);
    if (anchored) {
      const Eigen::Vector2d& w_nadir = problem.w_nadir;
      Eigen::Matrix<double, 2, 4> An;
      An << w_nadir.x(), -w_nadir.y(), 1, 0, w_nadir.y(), w_nadir.x(), 0, 1;
      for (size_t q = 0; q < problem.idx.size(); ++q) {
        const int k = problem.idx[q];
        const auto& g = problem.gnss[q];
        const double w = 1.0 / (problem.anchor_sigma[q] * problem.anchor_sigma[q]);
        add_block(4 * k, 4 * k, w * An.transpose() * An);
        rhs.segment<4>(4 * k) += w * An.transpose() * g.head<2>();
      }
    } else {
      // Gauge: the reference image at a = 1, b = 0, t = 0. (Soft GNSS
      // priors before the scale is known would let the layout shrink.)
      const double w_ref = 1e8;
      for (int d = 0; d < 4; ++d)
        trip.emplace_back(4 * problem.ref + d, 4 * problem.ref + d, w_ref);
      rhs(4 * problem.ref) += w_ref;
    }
    Eigen::SparseMatrix<double> N(4 * m, 4 * m);
    N.setFromTriplets(trip.begin(), trip.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(N);
    if (solver.info() != Eigen::Success) break;
    x = solver.solve(rhs);
    if (anchored) {
      // Scale gauge: ground residuals shrink with the layout, so the
      // mean height along each image's first-layout heading is held at
      // the median first-layout height (one linear constraint, exact by
      // a rank-one correction).
      const Eigen::VectorXd v = solver.solve(problem.u_scale);
      const double uv = problem.u_scale.dot(v);
      if (uv > 0) x -= v * ((problem.u_scale.dot(x) - problem.c_scale) / uv);
    }
    // Residuals -> robust sigma (MAD) and Huber weights.
    const std::vector<double> res = LayoutResiduals(problem, x);
    // The robust spread of these residuals sets the Huber weights and
    // the pair test. Anchored, the sigma of the normal equations stays
    // that of the first layout: re-estimated, it would follow a
    // shrinking layout down and shrink it further.
    const double spread = std::max(1e-9, 1.4826 * Median(res, 0) / std::sqrt(2.0) * 1.2);
    if (!anchored) sigma = spread;
    for (size_t k = 0; k < matches.size(); ++k) {
      const double r = res[k] / (spread * std::sqrt(2.0));
      weights[k] = r <= options.huber_k ? 1.0 : options.huber_k / r;
    }
    if (anchored) {
      // A pair whose median residual is far beyond the others' is false.
      std::vector<std::vector<double>> per_pair(num_pairs);
      for (size_t k = 0; k < matches.size(); ++k) per_pair[matches[k].pair].push_back(res[k]);
      std::vector<double> pair_median(num_pairs, 0);
      for (size_t p = 0; p < num_pairs; ++p)
        if (!per_pair[p].empty()) pair_median[p] = Median(per_pair[p], 0);
      for (size_t k = 0; k < matches.size(); ++k)
        if (pair_median[matches[k].pair] >
            std::max(options.max_pair_residual_sigmas * spread,
                     options.min_pair_residual_fraction * problem.h_scale))
          weights[k] = 0;
    }
  }
}

}  // namespace evortho
