#include "ortho/exposure.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>

#include "core/error.h"

namespace evortho {

std::string ExposureModeName(ExposureMode mode) {
  return mode == ExposureMode::kBlock ? "block" : "frame";
}

ExposureMode ExposureModeFromName(const std::string& name) {
  if (name == "frame") return ExposureMode::kFrame;
  if (name == "block") return ExposureMode::kBlock;
  throw Error("exposure mode must be frame or block, got '" + name + "'");
}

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
  if (mode != ExposureMode::kFrame && mode != ExposureMode::kBlock)
    return fail("exposure: unknown mode");
  if (blocks_per_side < 2 || blocks_per_side > 16)
    return fail("exposure: blocks_per_side must be in [2, 16]");
  if (!(block_smoothness >= 0) || !std::isfinite(block_smoothness))
    return fail("exposure: block_smoothness must be finite and >= 0");
  if (!(block_sigma_g > 0)) return fail("exposure: block_sigma_g must be > 0");
  return true;
}

ExposureSummary SolveGains(const ExposureOptions& options, int num_frames, int channels,
                           const std::vector<OverlapStats>& overlaps) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  EVORTHO_CHECK(channels >= 1 && channels <= 4);
  ExposureSummary summary;
  summary.gains.assign(num_frames, cv::Scalar::all(1.0));
  if (num_frames == 0) return summary;
  std::vector<const OverlapStats*> used;
  for (const auto& o : overlaps)
    if (o.n >= options.min_overlap_cells && o.i != o.j && o.i >= 0 && o.j >= 0 &&
        o.i < num_frames && o.j < num_frames)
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
      summary.gains[k][ch] = std::clamp(g[k], 1.0 / options.max_gain, options.max_gain);
    for (const OverlapStats* o : used) {
      const double iij = o->sum_i[ch] / o->n, iji = o->sum_j[ch] / o->n;
      ss_before += (iij - iji) * (iij - iji);
      const double d = summary.gains[o->i][ch] * iij - summary.gains[o->j][ch] * iji;
      ss_after += d * d;
    }
  }
  summary.gain_min = summary.gain_max = summary.gains[0][0];
  for (const cv::Scalar& g : summary.gains)
    for (int ch = 0; ch < channels; ++ch) {
      summary.gain_min = std::min(summary.gain_min, g[ch]);
      summary.gain_max = std::max(summary.gain_max, g[ch]);
    }
  if (!used.empty()) {
    summary.rms_step_before = std::sqrt(ss_before / (used.size() * channels));
    summary.rms_step_after = std::sqrt(ss_after / (used.size() * channels));
  }
  return summary;
}

namespace {

// Nodes and weights of the bilinear interpolation at lattice coordinate g on
// a lattice of `blocks` nodes (clamped to the border nodes).
inline void Bilinear1D(double g, int blocks, int* n0, double* t) {
  int n = static_cast<int>(std::floor(g));
  n = std::clamp(n, 0, blocks - 2);
  *n0 = n;
  *t = std::clamp(g - n, 0.0, 1.0);
}

// Lattice nodes (index y * B + x) and weights at (gx, gy).
inline void Bilinear2D(double gx, double gy, int blocks, int idx[4], double w[4]) {
  int x0, y0;
  double tx, ty;
  Bilinear1D(gx, blocks, &x0, &tx);
  Bilinear1D(gy, blocks, &y0, &ty);
  idx[0] = y0 * blocks + x0;
  idx[1] = idx[0] + 1;
  idx[2] = idx[0] + blocks;
  idx[3] = idx[2] + 1;
  w[0] = (1 - tx) * (1 - ty);
  w[1] = tx * (1 - ty);
  w[2] = (1 - tx) * ty;
  w[3] = tx * ty;
}

}  // namespace

double BlockGainAt(const cv::Mat& block_gains, double gx, double gy, int ch) {
  EVORTHO_CHECK(block_gains.depth() == CV_32F && block_gains.rows == block_gains.cols &&
                block_gains.rows >= 2 && ch >= 0 && ch < block_gains.channels());
  int idx[4];
  double w[4];
  Bilinear2D(gx, gy, block_gains.cols, idx, w);
  const float* g = block_gains.ptr<float>();
  const int nc = block_gains.channels();
  double v = 0;
  for (int k = 0; k < 4; ++k) v += w[k] * g[idx[k] * nc + ch];
  return v;
}

void ApplyBlockGains(const cv::Mat& block_gains, int width, int height, const cv::Mat& map_x,
                     const cv::Mat& map_y, cv::Mat* values) {
  const int B = block_gains.cols, nc = block_gains.channels();
  EVORTHO_CHECK(block_gains.depth() == CV_32F && block_gains.isContinuous() &&
                block_gains.rows == B && B >= 2 && width > 0 && height > 0);
  EVORTHO_CHECK(map_x.type() == CV_32F && map_y.type() == CV_32F &&
                map_x.size() == values->size() && map_y.size() == values->size() &&
                values->type() == CV_MAKETYPE(CV_32F, nc));
  const float* g = block_gains.ptr<float>();
  for (int r = 0; r < values->rows; ++r) {
    const float* mx = map_x.ptr<float>(r);
    const float* my = map_y.ptr<float>(r);
    float* v = values->ptr<float>(r);
    for (int c = 0; c < values->cols; ++c) {
      if (mx[c] < 0) continue;
      int idx[4];
      double w[4];
      Bilinear2D(LatticeCoordinate(mx[c], width, B), LatticeCoordinate(my[c], height, B), B, idx,
                 w);
      for (int ch = 0; ch < nc; ++ch) {
        const double gain = w[0] * g[idx[0] * nc + ch] + w[1] * g[idx[1] * nc + ch] +
                            w[2] * g[idx[2] * nc + ch] + w[3] * g[idx[3] * nc + ch];
        v[c * nc + ch] = static_cast<float>(v[c * nc + ch] * gain);
      }
    }
  }
}

namespace {

// Normal equations (lower triangle) of the block gains of channel `ch`:
// the data terms of the bins `used` (sorted by pair), the prior towards 1,
// the smoothness between neighbouring nodes and the unit mean per frame.
// Frame k's nodes are unknowns offset[k] .. offset[k] + B*B - 1 (-1: none).
void BlockNormalEquations(const ExposureOptions& options,
                          const std::vector<const BlockOverlapStats*>& used,
                          const std::vector<double>& cells,
                          const std::vector<cv::Scalar>& value_sum,
                          const std::vector<cv::Scalar>& g, const std::vector<int>& offset,
                          int num_unknowns, int ch, Eigen::SparseMatrix<double>* A_out,
                          Eigen::VectorXd* rhs_out) {
  using SpMat = Eigen::SparseMatrix<double>;
  const int num_frames = static_cast<int>(offset.size());
  const int B = options.blocks_per_side, nodes = B * B;
  const double inv_n2 = 1.0 / (options.sigma_n * options.sigma_n);
  const double inv_b2 = 1.0 / (options.block_sigma_g * options.block_sigma_g);
  // Normal equations, lower triangle. Data terms are summed in dense
  // node x node blocks (per frame: its own nodes; per pair: j's rows
  // against i's columns) and emitted once per block, not per bin.
  std::vector<Eigen::Triplet<double>> trip;
  auto add = [&](int r, int c, double v) {
    if (r >= c)
      trip.emplace_back(r, c, v);
    else
      trip.emplace_back(c, r, v);
  };
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(num_unknowns);
  std::vector<Eigen::MatrixXd> own(num_frames);
  for (int k = 0; k < num_frames; ++k) {
    if (offset[k] < 0) continue;
    own[k] = Eigen::MatrixXd::Zero(nodes, nodes);
    const double d = cells[k] / nodes;  // mean overlap cells per node
    const double mean = value_sum[k][ch] / cells[k];
    const double prior = d * inv_b2;
    const double smooth = options.block_smoothness * d * mean * mean * inv_n2;
    // Mean of the frame's relative gains = 1, ten times as strong as its
    // data: the per-frame gain keeps the frame's level, so a gradient
    // shared by the frames of a line cannot build up into a drifting world
    // field along it (which the overlaps alone cannot see).
    const double w_mean = 10 * cells[k] * mean * mean * inv_n2 / (double(nodes) * nodes);
    own[k].array() += w_mean;
    rhs.segment(offset[k], nodes).array() += w_mean * nodes;
    for (int y = 0; y < B; ++y)
      for (int x = 0; x < B; ++x) {
        const int u = y * B + x;
        own[k](u, u) += prior;
        rhs[offset[k] + u] += prior;
        for (int v : {x + 1 < B ? u + 1 : -1, y + 1 < B ? u + B : -1}) {
          if (v < 0 || smooth <= 0) continue;
          own[k](u, u) += smooth;
          own[k](v, v) += smooth;
          own[k](v, u) -= smooth;
          own[k](u, v) -= smooth;
        }
      }
  }
  Eigen::MatrixXd cross(nodes, nodes);  // rows: nodes of j, columns: of i
  for (size_t start = 0; start < used.size();) {
    const int i = used[start]->i, j = used[start]->j;
    size_t end = start;
    cross.setZero();
    for (; end < used.size() && used[end]->i == i && used[end]->j == j; ++end) {
      const BlockOverlapStats* b = used[end];
      const double a = g[i][ch] * b->mean_i[ch], c = g[j][ch] * b->mean_j[ch];
      int ii[4], jj[4];
      double wi[4], wj[4];
      Bilinear2D(b->gx_i[ch], b->gy_i[ch], B, ii, wi);
      Bilinear2D(b->gx_j[ch], b->gy_j[ch], B, jj, wj);
      const double w = b->n * inv_n2;
      // Residual a h_i - c h_j: J = (a wi, -c wj); w J J^T.
      for (int p = 0; p < 4; ++p)
        for (int q = 0; q < 4; ++q) {
          own[i](ii[p], ii[q]) += w * a * a * wi[p] * wi[q];
          own[j](jj[p], jj[q]) += w * c * c * wj[p] * wj[q];
          cross(jj[p], ii[q]) -= w * a * c * wj[p] * wi[q];
        }
    }
    for (int c = 0; c < nodes; ++c)
      for (int r = 0; r < nodes; ++r)
        if (cross(r, c) != 0) add(offset[j] + r, offset[i] + c, cross(r, c));
    start = end;
  }
  for (int k = 0; k < num_frames; ++k) {
    if (offset[k] < 0) continue;
    for (int c = 0; c < nodes; ++c)
      for (int r = c; r < nodes; ++r)
        if (own[k](r, c) != 0) trip.emplace_back(offset[k] + r, offset[k] + c, own[k](r, c));
  }
  SpMat A(num_unknowns, num_unknowns);
  A.setFromTriplets(trip.begin(), trip.end());
  trip.clear();
  trip.shrink_to_fit();
  *A_out = std::move(A);
  *rhs_out = std::move(rhs);
}

}  // namespace

// Steps per channel: normal equations -> conjugate gradients from h = 1 ->
// clamped gains -> residuals before and after.
void SolveBlockGains(const ExposureOptions& options, int num_frames, int channels,
                     const std::vector<BlockOverlapStats>& bins, ExposureSummary* summary) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  EVORTHO_CHECK(channels >= 1 && channels <= 4);
  EVORTHO_CHECK(static_cast<int>(summary->gains.size()) == num_frames);
  const int B = options.blocks_per_side, nodes = B * B;
  summary->mode = "block";
  summary->blocks_per_side = B;
  summary->block_gains.assign(num_frames, cv::Mat());
  summary->block_gain_min = summary->block_gain_max = 1;
  summary->block_rms_before = summary->block_rms_after = 0;
  std::vector<const BlockOverlapStats*> used;
  for (const auto& b : bins)
    if (b.n > 0 && b.i != b.j && b.i >= 0 && b.j >= 0 && b.i < num_frames && b.j < num_frames)
      used.push_back(&b);
  summary->num_block_bins = static_cast<int>(used.size());
  if (used.empty()) return;
  // Per frame: overlap cells (counted once per pair) and the mean value with
  // its per-frame gain; unknowns only for frames with bins.
  std::vector<double> cells(num_frames, 0);
  std::vector<cv::Scalar> value_sum(num_frames, cv::Scalar::all(0));
  const auto& g = summary->gains;
  for (const BlockOverlapStats* b : used) {
    cells[b->i] += b->n;
    cells[b->j] += b->n;
    for (int ch = 0; ch < channels; ++ch) {
      value_sum[b->i][ch] += b->n * g[b->i][ch] * b->mean_i[ch];
      value_sum[b->j][ch] += b->n * g[b->j][ch] * b->mean_j[ch];
    }
  }
  std::vector<int> offset(num_frames, -1);
  int num_unknowns = 0;
  for (int k = 0; k < num_frames; ++k)
    if (cells[k] > 0) {
      offset[k] = num_unknowns;
      num_unknowns += nodes;
      summary->block_gains[k] = cv::Mat(B, B, CV_MAKETYPE(CV_32F, channels), cv::Scalar::all(1));
    }
  double ss_before = 0, ss_after = 0, n_sum = 0;
  double hmin = 1e30, hmax = -1e30;
  using SpMat = Eigen::SparseMatrix<double>;
  // Bins of one pair are consecutive (pair order as given).
  std::stable_sort(used.begin(), used.end(),
                   [](const BlockOverlapStats* a, const BlockOverlapStats* b) {
                     return a->i != b->i ? a->i < b->i : a->j < b->j;
                   });
  int iterations = 0;
  for (int ch = 0; ch < channels; ++ch) {
    Eigen::SparseMatrix<double> A;
    Eigen::VectorXd rhs;
    BlockNormalEquations(options, used, cells, value_sum, g, offset, num_unknowns, ch, &A, &rhs);
    // Conjugate gradients from h = 1 (the system is symmetric positive
    // definite and well conditioned by the prior; a sparse Cholesky fills in
    // badly when each frame overlaps tens of others).
    Eigen::ConjugateGradient<SpMat, Eigen::Lower> solver;
    solver.setTolerance(1e-10);
    solver.setMaxIterations(2000);
    solver.compute(A);
    Eigen::VectorXd h = Eigen::VectorXd::Ones(num_unknowns);
    if (solver.info() == Eigen::Success) {
      const Eigen::VectorXd s = solver.solveWithGuess(rhs, h);
      if (s.allFinite()) h = s;
      iterations = std::max(iterations, static_cast<int>(solver.iterations()));
    }
    for (int k = 0; k < num_frames; ++k) {
      if (offset[k] < 0) continue;
      // The total gain g * h stays within [1 / max_gain, max_gain].
      const double lo = 1.0 / (options.max_gain * g[k][ch]), hi = options.max_gain / g[k][ch];
      float* out = summary->block_gains[k].ptr<float>();
      for (int u = 0; u < nodes; ++u) {
        const double v = std::clamp(h[offset[k] + u], lo, hi);
        out[u * channels + ch] = static_cast<float>(v);
        hmin = std::min(hmin, v);
        hmax = std::max(hmax, v);
      }
    }
    for (const BlockOverlapStats* b : used) {
      const double a = g[b->i][ch] * b->mean_i[ch], c = g[b->j][ch] * b->mean_j[ch];
      const double hi = BlockGainAt(summary->block_gains[b->i], b->gx_i[ch], b->gy_i[ch], ch);
      const double hj = BlockGainAt(summary->block_gains[b->j], b->gx_j[ch], b->gy_j[ch], ch);
      ss_before += b->n * (a - c) * (a - c);
      ss_after += b->n * (a * hi - c * hj) * (a * hi - c * hj);
      n_sum += b->n;
    }
  }
  summary->block_gain_min = hmin;
  summary->block_gain_max = hmax;
  summary->block_rms_before = std::sqrt(ss_before / n_sum);
  summary->block_rms_after = std::sqrt(ss_after / n_sum);
  summary->block_iterations = iterations;
}

}  // namespace evortho
