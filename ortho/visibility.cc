// DSM occlusion by ray marching with block skipping (see visibility.h).
#include "ortho/visibility.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include <Eigen/Dense>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {

bool VisibilityOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "visibility: " + m;
    return false;
  };
  if (!(step_cells > 0 && step_cells <= 4)) return fail("step_cells must be in (0, 4]");
  if (!(min_step_m > 0 && min_step_m < 100)) return fail("min_step_m must be in (0, 100)");
  if (!(clearance_m >= 0 && clearance_m < 100)) return fail("clearance_m must be in [0, 100)");
  if (block_cells < 1 || block_cells > 1024) return fail("block_cells must be in [1, 1024]");
  return true;
}

namespace {

// Features of the ENU -> UTM fit; x, y scaled by 1/scale for conditioning.
// The z x, z y terms: the ENU up axis tilts against the UTM vertical away
// from the origin (by ~distance / earth radius).
Eigen::Matrix<double, 9, 1> Features(const Eigen::Vector3d& enu, double scale) {
  const double x = enu.x() / scale, y = enu.y() / scale, z = enu.z();
  Eigen::Matrix<double, 9, 1> f;
  f << 1, x, y, z, x * x, y * y, x * y, z * x, z * y;
  return f;
}

}  // namespace

DsmOcclusion::DsmOcclusion(const VisibilityOptions& options, const HeightGrid& grid,
                           const SiteFrame& site)
    : options_(options), grid_(grid) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  EVORTHO_CHECK(!grid.empty() && site.valid());
  step_m_ = std::max(options.step_cells * grid.cell_m, options.min_step_m);
  const int rows = grid.heights.rows, cols = grid.heights.cols;
  // Max-height blocks; a block also covers the next cell in each direction,
  // which bilinear interpolation inside the block reads.
  const int B = options.block_cells;
  const int brows = (rows + B - 1) / B, bcols = (cols + B - 1) / B;
  const double lowest = -std::numeric_limits<double>::infinity();
  block_max_ = cv::Mat(brows, bcols, CV_64F, cv::Scalar(lowest));
  double h_min = std::numeric_limits<double>::infinity();
  max_height_ = lowest;
  for (int r = 0; r < rows; ++r) {
    const double* h = grid.heights.ptr<double>(r);
    for (int c = 0; c < cols; ++c) {
      if (!(h[c] == h[c])) continue;
      max_height_ = std::max(max_height_, h[c]);
      h_min = std::min(h_min, h[c]);
      // Cell (r, c) is read by the blocks containing (r, c), (r-1, c), (r, c-1), (r-1, c-1).
      for (int dr = 0; dr <= 1; ++dr)
        for (int dc = 0; dc <= 1; ++dc) {
          const int rr = r - dr, cc = c - dc;
          if (rr < 0 || cc < 0) continue;
          double& m = block_max_.at<double>(rr / B, cc / B);
          m = std::max(m, h[c]);
        }
    }
  }
  if (!std::isfinite(max_height_)) max_height_ = h_min = 0;
  // Coarser levels, 4x4 blocks of the level below each, up to a few blocks
  // over the grid: a ray far from buildings clears metres per lookup.
  levels_.push_back({B, block_max_});
  while (levels_.back().max.rows > 2 || levels_.back().max.cols > 2) {
    const Level& fine = levels_.back();
    Level coarse;
    coarse.cells = fine.cells * 4;
    coarse.max =
        cv::Mat((fine.max.rows + 3) / 4, (fine.max.cols + 3) / 4, CV_64F, cv::Scalar(lowest));
    for (int r = 0; r < fine.max.rows; ++r)
      for (int c = 0; c < fine.max.cols; ++c) {
        double& m = coarse.max.at<double>(r / 4, c / 4);
        m = std::max(m, fine.max.at<double>(r, c));
      }
    levels_.push_back(std::move(coarse));
    if (levels_.size() >= 6) break;
  }
  // ENU -> UTM over the grid's extent and height range: least squares on
  // exact conversions (UTM is smooth; a quadratic absorbs the scale,
  // convergence and earth-curvature terms over a site).
  const double e0 = grid.x0, e1 = grid.x0 + cols * grid.cell_m;
  const double n1 = grid.y0, n0 = grid.y0 - rows * grid.cell_m;
  std::vector<Eigen::Vector3d> enu, utm;
  for (int i = 0; i <= 4; ++i)
    for (int j = 0; j <= 4; ++j)
      for (double h : {h_min - 10, 0.5 * (h_min + max_height_), max_height_ + 100}) {
        const Eigen::Vector3d u(e0 + (e1 - e0) * i / 4, n0 + (n1 - n0) * j / 4, h);
        utm.push_back(u);
        enu.push_back(site.EnuFromUtm(u));
      }
  double scale = 1;
  for (const auto& p : enu) scale = std::max(scale, p.head<2>().cwiseAbs().maxCoeff());
  scale_ = scale;
  Eigen::MatrixXd A(enu.size(), 9);
  Eigen::MatrixXd b(enu.size(), 3);
  for (size_t k = 0; k < enu.size(); ++k) {
    A.row(k) = Features(enu[k], scale).transpose();
    b.row(k) = utm[k].transpose();
  }
  const Eigen::MatrixXd sol = A.colPivHouseholderQr().solve(b);  // 9 x 3
  coef_ = sol.transpose();
  fit_residual_m_ = ((A * sol) - b).cwiseAbs().maxCoeff();
  LogInfo("visibility", Str() << "occlusion test on the DSM (" << cols << "x" << rows
                              << " cells, blocks of " << B << ", step " << step_m_
                              << " m, clearance " << options.clearance_m
                              << " m, ENU->UTM fit residual " << fit_residual_m_ << " m)");
}

Eigen::Vector3d DsmOcclusion::UtmOfEnu(const Eigen::Vector3d& enu) const {
  return coef_ * Features(enu, scale_);
}

bool DsmOcclusion::Occluded(const Eigen::Vector3d& point_enu,
                            const Eigen::Vector3d& center_enu) const {
  return OccludedUtm(UtmOfEnu(point_enu), UtmOfEnu(center_enu));
}

bool DsmOcclusion::OccludedUtm(const Eigen::Vector3d& p, const Eigen::Vector3d& c) const {
  rays_.fetch_add(1, std::memory_order_relaxed);
  const Eigen::Vector2d d = (c - p).head<2>();
  const double length = d.norm();
  if (!(length > 1e-9)) return false;  // vertical ray: nothing above the surface point
  const Eigen::Vector2d dir = d / length;
  const double slope = (c.z() - p.z()) / length;  // height gained per metre
  const double clear = options_.clearance_m;
  double s_end = length;
  if (slope > 0) s_end = std::min(s_end, (max_height_ + clear - p.z()) / slope);
  const HeightGrid& g = grid_;
  const int rows = g.heights.rows, cols = g.heights.cols;
  double s = step_m_;
  while (s < s_end) {
    const double e = p.x() + s * dir.x(), n = p.y() + s * dir.y();
    const double z = p.z() + s * slope;
    const double u = (e - g.x0) / g.cell_m - 0.5, v = (g.y0 - n) / g.cell_m - 0.5;
    if (slope >= 0 && u >= 0 && v >= 0 && u < cols && v < rows) {
      // The coarsest block the rising ray clears from here: jump to where it
      // leaves it.
      bool jumped = false;
      for (int L = static_cast<int>(levels_.size()) - 1; L >= 0 && !jumped; --L) {
        const int Bl = levels_[L].cells;
        const int bc = static_cast<int>(u) / Bl, br = static_cast<int>(v) / Bl;
        if (levels_[L].max.at<double>(br, bc) > z + clear) continue;
        double s_exit = std::numeric_limits<double>::infinity();
        if (dir.x() > 1e-12)
          s_exit = std::min(s_exit, (g.x0 + ((bc + 1) * Bl + 0.5) * g.cell_m - p.x()) / dir.x());
        else if (dir.x() < -1e-12)
          s_exit = std::min(s_exit, (g.x0 + (bc * Bl + 0.5) * g.cell_m - p.x()) / dir.x());
        if (dir.y() > 1e-12)
          s_exit = std::min(s_exit, (g.y0 - (br * Bl + 0.5) * g.cell_m - p.y()) / dir.y());
        else if (dir.y() < -1e-12)
          s_exit = std::min(s_exit, (g.y0 - ((br + 1) * Bl + 0.5) * g.cell_m - p.y()) / dir.y());
        s = std::max(s + 1e-6, s_exit + 1e-6);
        jumped = true;
      }
      if (jumped) continue;
    }
    const double h = g.HeightAt(e, n);
    if (h == h && h > z + clear) {
      occluded_.fetch_add(1, std::memory_order_relaxed);
      return true;
    }
    s += step_m_;
  }
  return false;
}

}  // namespace evortho
