// DSM gridding: median per cell (robust to SfM outliers, as in ODM's
// "idw + median" pipelines), spike rejection against the local median,
// push-pull fill (Gortler et al., "The Lumigraph", SIGGRAPH 1996, sec. 3.3)
// and a median filter, which keeps roof edges as steps (Gaussian smoothing,
// optional, turns them into ramps that lift the ground next to buildings).
#include "ortho/dsm.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/geotiff.h"
#include "ortho/blend.h"

namespace evortho {

bool DsmOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (!std::isfinite(cell_m) || cell_m > 1000) return fail("dsm: cell_m must be <= 1000 m");
  if (!(auto_cell_spacings >= 0.25 && auto_cell_spacings <= 20))
    return fail("dsm: auto_cell_spacings must be in [0.25, 20]");
  if (!(cell_quantile >= 0 && cell_quantile <= 1))
    return fail("dsm: cell_quantile must be in [0, 1]");
  if (median_filter_cells != 0 && median_filter_cells != 3 && median_filter_cells != 5)
    return fail("dsm: median_filter_cells must be 0, 3 or 5");
  if (!(outlier_threshold_m > 0)) return fail("dsm: outlier_threshold_m must be > 0");
  if (!(smoothing_cells >= 0 && smoothing_cells <= 50))
    return fail("dsm: smoothing_cells must be in [0, 50]");
  if (!(margin_m >= 0)) return fail("dsm: margin_m must be >= 0");
  if (max_cells < 16) return fail("dsm: max_cells must be >= 16");
  if (min_support < 0 || min_support > 24) return fail("dsm: min_support must be in [0, 24]");
  return true;
}

namespace {

// Grows the valid cells into the NaN ones, one ring per pass, each new cell
// taking the lowest of its valid 8-neighbours.
void FillFromLowest(cv::Mat* f, cv::Mat* valid) {
  const int rows = f->rows, cols = f->cols;
  std::vector<cv::Point> ring;
  for (;;) {
    ring.clear();
    std::vector<float> value;
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        if (valid->at<uchar>(r, c)) continue;
        float lowest = std::numeric_limits<float>::infinity();
        for (int dr = -1; dr <= 1; ++dr)
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr, cc = c + dc;
            if (rr < 0 || cc < 0 || rr >= rows || cc >= cols || !valid->at<uchar>(rr, cc)) continue;
            lowest = std::min(lowest, f->at<float>(rr, cc));
          }
        if (std::isfinite(lowest)) {
          ring.emplace_back(c, r);
          value.push_back(lowest);
        }
      }
    if (ring.empty()) return;
    for (size_t k = 0; k < ring.size(); ++k) {
      f->at<float>(ring[k]) = value[k];
      valid->at<uchar>(ring[k]) = 255;
    }
  }
}

// Fills NaN cells and smooths (median, then Gaussian).
void FillAndSmooth(const DsmOptions& options, cv::Mat* heights) {
  cv::Mat valid = *heights == *heights;  // not NaN
  cv::Mat f;
  heights->convertTo(f, CV_32F);
  f.setTo(0, ~valid);
  // Fill relative to the mean so that float precision is not wasted on the
  // absolute height (hundreds of metres).
  const double mean = cv::mean(f, valid)[0];
  f -= mean;
  f.setTo(0, ~valid);
  if (options.fill == DsmFill::kLowest && cv::countNonZero(valid) > 0) {
    FillFromLowest(&f, &valid);
  } else if (options.fill == DsmFill::kNearest && cv::countNonZero(valid) > 0) {
    // Every hole takes the value of the nearest valid cell (exact Euclidean
    // distance transform with labels): steps stay steps.
    cv::Mat dist, labels;
    cv::distanceTransform(~valid, dist, labels, cv::DIST_L2, cv::DIST_MASK_5, cv::DIST_LABEL_PIXEL);
    std::vector<float> value_of_label(static_cast<size_t>(f.total()) + 1, 0.f);
    for (int r = 0; r < f.rows; ++r)
      for (int c = 0; c < f.cols; ++c)
        if (valid.at<uchar>(r, c)) value_of_label[labels.at<int>(r, c)] = f.at<float>(r, c);
    for (int r = 0; r < f.rows; ++r)
      for (int c = 0; c < f.cols; ++c)
        if (!valid.at<uchar>(r, c)) f.at<float>(r, c) = value_of_label[labels.at<int>(r, c)];
  } else {
    FillInvalid(valid, &f);
  }
  if (options.median_filter_cells > 0) cv::medianBlur(f, f, options.median_filter_cells);
  const double sigma = options.smoothing_cells;
  if (sigma > 0) {
    const int k = 2 * static_cast<int>(std::ceil(3 * sigma)) + 1;
    cv::GaussianBlur(f, f, cv::Size(k, k), sigma, sigma, cv::BORDER_REPLICATE);
  }
  f.convertTo(*heights, CV_64F);
  *heights += mean;
}

}  // namespace

HeightGrid BuildDsmFromPoints(const DsmOptions& options, const Scene& scene, DsmSummary* summary) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  if (!scene.site.valid()) throw Error("dsm: scene has no site frame");
  std::vector<Eigen::Vector3d> utm;
  for (const auto& p : scene.points)
    if (p.xyz.allFinite()) utm.push_back(scene.site.UtmFromEnu(p.xyz));
  if (utm.size() < 10)
    throw Error(Str() << "dsm from points: only " << utm.size()
                      << " sparse points (need >= 10; use --surface plane or --dsm FILE)");
  // Extent from the 0.5-99.5 % quantiles: a few far-off mistriangulated
  // points must not stretch the grid (and, filled, the mosaic) over
  // hundreds of metres.
  auto quantile = [&](int axis, double q) {
    std::vector<double> v;
    v.reserve(utm.size());
    for (const auto& u : utm) v.push_back(u[axis]);
    return Quantile(std::move(v), q);
  };
  Eigen::Vector2d lo(quantile(0, 0.005), quantile(1, 0.005));
  Eigen::Vector2d hi(quantile(0, 0.995), quantile(1, 0.995));
  double cell = options.cell_m;
  if (cell <= 0) {
    const double area = std::max(1.0, (hi - lo).prod());
    cell = std::max(0.25, options.auto_cell_spacings * std::sqrt(area / utm.size()));
  }
  lo.array() -= options.margin_m;
  hi.array() += options.margin_m;
  HeightGrid g;
  g.cell_m = cell;
  g.x0 = std::floor(lo.x() / cell) * cell;
  g.y0 = std::ceil(hi.y() / cell) * cell;
  const int cols = static_cast<int>(std::ceil((hi.x() - g.x0) / cell));
  const int rows = static_cast<int>(std::ceil((g.y0 - lo.y()) / cell));
  if (static_cast<double>(cols) * rows > options.max_cells)
    throw Error(Str() << "dsm would have " << cols << "x" << rows << " cells: raise cell_m");
  // Median per cell.
  std::vector<std::vector<double>> bins(static_cast<size_t>(cols) * rows);
  for (const auto& u : utm) {
    const int c = static_cast<int>((u.x() - g.x0) / cell);
    const int r = static_cast<int>((g.y0 - u.y()) / cell);
    if (c >= 0 && r >= 0 && c < cols && r < rows) bins[r * cols + c].push_back(u.z());
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  g.heights = cv::Mat(rows, cols, CV_64F, cv::Scalar(nan));
  int with_points = 0;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      auto& b = bins[r * cols + c];
      if (b.empty()) continue;
      g.heights.at<double>(r, c) = Quantile(std::move(b), options.cell_quantile);
      ++with_points;
    }
  // Spikes / pits: compare with the median of the valid 5x5 neighbours;
  // a cell with almost no neighbours is compared with the median of all
  // cells instead, with a wider margin (relief may vary across the site).
  std::vector<double> all_cells;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double h = g.heights.at<double>(r, c);
      if (h == h) all_cells.push_back(h);
    }
  const double global_median = Median(std::move(all_cells), 0);
  int outliers = 0;
  cv::Mat cleaned = g.heights.clone();
  std::vector<double> nb;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const double h = g.heights.at<double>(r, c);
      if (h != h) continue;
      nb.clear();
      for (int dr = -2; dr <= 2; ++dr)
        for (int dc = -2; dc <= 2; ++dc) {
          const int rr = r + dr, cc = c + dc;
          if ((dr || dc) && rr >= 0 && cc >= 0 && rr < rows && cc < cols) {
            const double v = g.heights.at<double>(rr, cc);
            if (v == v) nb.push_back(v);
          }
        }
      if (nb.size() < 3) {
        if (std::abs(h - global_median) > 10 * options.outlier_threshold_m) {
          cleaned.at<double>(r, c) = nan;
          ++outliers;
        }
        continue;
      }
      // Supported by enough neighbours at its height (a sparsely matched
      // roof among ground cells), it is not a spike.
      int support = 0;
      for (double v : nb) support += std::abs(v - h) <= options.outlier_threshold_m;
      if (options.min_support > 0 && support >= options.min_support) continue;
      std::nth_element(nb.begin(), nb.begin() + nb.size() / 2, nb.end());
      if (std::abs(h - nb[nb.size() / 2]) > options.outlier_threshold_m) {
        cleaned.at<double>(r, c) = nan;
        ++outliers;
      }
    }
  g.heights = cleaned;
  FillAndSmooth(options, &g.heights);
  if (summary) {
    summary->cols = cols;
    summary->rows = rows;
    summary->cell_m = cell;
    summary->num_points = static_cast<int>(utm.size());
    summary->cells_with_points = with_points;
    summary->outlier_cells = outliers;
    summary->coverage = 1.0;
    summary->source = "points";
  }
  LogInfo("dsm", Str() << "DSM " << cols << "x" << rows << " cells of " << cell << " m from "
                       << utm.size() << " points (" << with_points << " cells with points, "
                       << outliers << " outlier cells)");
  return g;
}

HeightGrid LoadDsm(const std::string& path, const SiteFrame& site, const Eigen::Vector2d& lo,
                   const Eigen::Vector2d& hi, double cell_m, DsmSummary* summary) {
  const RasterInfo info = ReadRasterInfo(path);
  if (!info.has_geotransform) throw Error("DSM has no geotransform", path);
  if (info.crs_wkt.empty()) throw Error("DSM has no CRS", path, "crs");
  const std::string utm_crs = CrsFromEpsg(site.utm().Epsg());
  double cell = cell_m;
  if (cell <= 0) {
    // The DSM's pixel size in metres: transform two neighbouring pixel
    // centres of the DSM's middle into UTM.
    const Eigen::Vector2d a = info.GeoFromPixel(info.width / 2.0, info.height / 2.0);
    const Eigen::Vector2d b = info.GeoFromPixel(info.width / 2.0 + 1, info.height / 2.0 + 1);
    const auto t = TransformPoints(info.crs_wkt, utm_crs, {{a.x(), a.y(), 0}, {b.x(), b.y(), 0}});
    cell = std::max(0.05, (t[1] - t[0]).head<2>().norm() / std::sqrt(2.0));
    if (!std::isfinite(cell)) throw Error("cannot transform the DSM's CRS to UTM", path, "crs");
  }
  HeightGrid g;
  g.cell_m = cell;
  g.x0 = std::floor(lo.x() / cell) * cell;
  g.y0 = std::ceil(hi.y() / cell) * cell;
  const int cols = std::max(1, static_cast<int>(std::ceil((hi.x() - g.x0) / cell)));
  const int rows = std::max(1, static_cast<int>(std::ceil((g.y0 - lo.y()) / cell)));
  if (static_cast<double>(cols) * rows > (64 << 20))
    throw Error(Str() << "DSM grid over the mosaic would be " << cols << "x" << rows
                      << " cells: give a coarser DSM cell size",
                path);
  g.heights = WarpBandToGrid(path, 1, g.Geotransform(), utm_crs, cv::Size(cols, rows));
  const cv::Mat valid = g.heights == g.heights;
  const double coverage = static_cast<double>(cv::countNonZero(valid)) / (cols * rows);
  if (coverage == 0)
    throw Error("DSM does not cover the mosaic area (no overlap with the frames' footprints)",
                path);
  if (coverage < 0.999)
    LogWarning("dsm", Str() << path << " covers " << 100 * coverage
                            << " % of the mosaic area; the ground plane is used elsewhere");
  if (summary) {
    summary->cols = cols;
    summary->rows = rows;
    summary->cell_m = cell;
    summary->coverage = coverage;
    summary->source = path;
  }
  LogInfo("dsm", Str() << "DSM " << path << " warped to " << cols << "x" << rows << " cells of "
                       << cell << " m (EPSG:" << site.utm().Epsg() << "), coverage "
                       << 100 * coverage << " %");
  return g;
}

DsmErrorStats CompareDsm(const HeightGrid& dsm, const HeightGrid& reference, double threshold_m,
                         double tolerance_m) {
  DsmErrorStats st;
  std::vector<double> ref_all;
  const cv::Mat& rh = reference.heights;
  for (int r = 0; r < rh.rows; ++r)
    for (int c = 0; c < rh.cols; ++c)
      if (std::isfinite(rh.at<double>(r, c))) ref_all.push_back(rh.at<double>(r, c));
  st.ground_m = Median(std::move(ref_all), 0);
  double ss[2] = {0, 0}, sum[2] = {0, 0};
  int64_t n[2] = {0, 0}, within[2] = {0, 0};
  for (int r = 0; r < rh.rows; ++r) {
    const double nn = reference.y0 - (r + 0.5) * reference.cell_m;
    for (int c = 0; c < rh.cols; ++c) {
      const double ref = rh.at<double>(r, c);
      if (!std::isfinite(ref)) continue;
      const double h = dsm.HeightAt(reference.x0 + (c + 0.5) * reference.cell_m, nn);
      if (!std::isfinite(h)) continue;
      const int k = ref > st.ground_m + threshold_m ? 1 : 0;
      const double e = h - ref;
      ++n[k];
      ss[k] += e * e;
      sum[k] += e;
      within[k] += std::abs(e) <= tolerance_m;
    }
  }
  st.ground_cells = n[0];
  st.elevated_cells = n[1];
  if (n[0]) {
    st.rmse_ground_m = std::sqrt(ss[0] / n[0]);
    st.bias_ground_m = sum[0] / n[0];
    st.within_ground = static_cast<double>(within[0]) / n[0];
  }
  if (n[1]) {
    st.rmse_elevated_m = std::sqrt(ss[1] / n[1]);
    st.bias_elevated_m = sum[1] / n[1];
    st.within_elevated = static_cast<double>(within[1]) / n[1];
  }
  return st;
}

void WriteDsm(const std::string& path, const HeightGrid& grid, int epsg) {
  cv::Mat f;
  grid.heights.convertTo(f, CV_32F);
  f.setTo(-9999.0f, ~(grid.heights == grid.heights));
  GeoTiffWriterOptions opt;
  opt.alpha = false;
  opt.nodata = -9999.0;
  opt.tile_size = 256;
  WriteGeoTiff(path, f, grid.Geotransform(), CrsFromEpsg(epsg), opt);
}

}  // namespace evortho
