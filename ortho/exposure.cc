#include "ortho/exposure.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Sparse>

#include "core/error.h"

namespace evortho {

bool ExposureOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!(sigma_n > 0)) return fail("exposure: sigma_n must be > 0");
  if (!(sigma_g > 0)) return fail("exposure: sigma_g must be > 0");
  if (max_cells < 1000) return fail("exposure: max_cells must be >= 1000");
  if (min_overlap_cells < 1) return fail("exposure: min_overlap_cells must be >= 1");
  if (!(max_gain > 1)) return fail("exposure: max_gain must be > 1");
  return true;
}

ExposureSummary SolveGains(const ExposureOptions& options, int num_frames,
                           int channels,
                           const std::vector<OverlapStats>& overlaps) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  EVORTHO_CHECK(channels >= 1 && channels <= 4);
  ExposureSummary summary;
  summary.gains.assign(num_frames, cv::Scalar::all(1.0));
  if (num_frames == 0) return summary;
  std::vector<const OverlapStats*> used;
  for (const auto& o : overlaps)
    if (o.n >= options.min_overlap_cells && o.i != o.j && o.i >= 0 &&
        o.j >= 0 && o.i < num_frames && o.j < num_frames)
      used.push_back(&o);
  summary.num_overlaps = static_cast<int>(used.size());
  const double inv_n2 = 1.0 / (options.sigma_n * options.sigma_n);
  const double inv_g2 = 1.0 / (options.sigma_g * options.sigma_g);
  double ss_before = 0, ss_after = 0;
  for (int ch = 0; ch < channels; ++ch) {
    std::vector<Eigen::Triplet<double>> trip;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(num_frames);
    // A frame without overlaps keeps gain 1 through a weak prior.
    for (int k = 0; k < num_frames; ++k) {
      trip.emplace_back(k, k, 1e-6 * inv_g2);
      b[k] += 1e-6 * inv_g2;
    }
    // Derivative of e w.r.t. g_k over ordered pairs (k, j):
    //   A_kk += N (2 I_kj^2 / sn^2 + 1 / sg^2), A_kj -= 2 N I_kj I_jk / sn^2,
    //   b_k += N / sg^2.
    for (const OverlapStats* o : used) {
      const double iij = o->sum_i[ch] / o->n, iji = o->sum_j[ch] / o->n;
      for (int dir = 0; dir < 2; ++dir) {
        const int k = dir ? o->j : o->i, j = dir ? o->i : o->j;
        const double ikj = dir ? iji : iij, ijk = dir ? iij : iji;
        trip.emplace_back(k, k, o->n * (2 * ikj * ikj * inv_n2 + inv_g2));
        trip.emplace_back(k, j, -2 * o->n * ikj * ijk * inv_n2);
        b[k] += o->n * inv_g2;
      }
    }
    Eigen::SparseMatrix<double> A(num_frames, num_frames);
    A.setFromTriplets(trip.begin(), trip.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(A);
    Eigen::VectorXd g = Eigen::VectorXd::Ones(num_frames);
    if (solver.info() == Eigen::Success) {
      const Eigen::VectorXd s = solver.solve(b);
      if (solver.info() == Eigen::Success && s.allFinite()) g = s;
    }
    for (int k = 0; k < num_frames; ++k)
      summary.gains[k][ch] =
          std::clamp(g[k], 1.0 / options.max_gain, options.max_gain);
    for (const OverlapStats* o : used) {
      const double iij = o->sum_i[ch] / o->n, iji = o->sum_j[ch] / o->n;
      ss_before += (iij - iji) * (iij - iji);
      const double d = summary.gains[o->i][ch] * iij - summary.gains[o->j][ch] * iji;
      ss_after += d * d;
    }
  }
  if (!used.empty()) {
    summary.rms_step_before = std::sqrt(ss_before / (used.size() * channels));
    summary.rms_step_after = std::sqrt(ss_after / (used.size() * channels));
  }
  return summary;
}

}  // namespace evortho
