#include "eval/evaluation.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include <ogr_spatialref.h>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/geotiff.h"
#include "io/image_io.h"

namespace evortho {

bool LocalShiftOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "local shifts: " + m;
    return false;
  };
  if (patch_px < 16) return fail("patch_px must be >= 16");
  if (step_px < 1) return fail("step_px must be >= 1");
  if (!(min_texture_std >= 0)) return fail("min_texture_std must be >= 0");
  if (!(min_response >= 0 && min_response < 1)) return fail("min_response must be in [0, 1)");
  if (max_patches < 1) return fail("max_patches must be >= 1");
  if (!(spectral_sigma > 0)) return fail("spectral_sigma must be > 0");
  return true;
}

bool SimilarityFitOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "similarity fit: " + m;
    return false;
  };
  if (!(reject_sigmas > 0)) return fail("reject_sigmas must be > 0");
  if (!(min_reject_px >= 0)) return fail("min_reject_px must be >= 0");
  if (rounds < 0) return fail("rounds must be >= 0");
  for (int f : coarse_factors)
    if (f < 2) return fail("coarse factors must be >= 2");
  if (min_level_points < 3) return fail("min_level_points must be >= 3");
  return true;
}

bool EvalOptions::Check(std::string* error) const {
  if (!registration.Check(error)) return false;
  if (!similarity.Check(error)) return false;
  if (!ssim.Check(error)) return false;
  if (!shifts.Check(error)) return false;
  if (diff_panel_max_px < 16) {
    if (error) *error = "diff_panel_max_px must be >= 16";
    return false;
  }
  if (!(elevated_threshold_m >= 0) || !std::isfinite(elevated_threshold_m)) {
    if (error) *error = "elevated_threshold_m must be >= 0";
    return false;
  }
  return true;
}

namespace {

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  std::sort(v.begin(), v.end());
  // Linear interpolation between order statistics (numpy's default).
  const double pos = q * (v.size() - 1);
  const size_t i = size_t(std::floor(pos));
  const size_t j = std::min(v.size() - 1, i + 1);
  return v[i] + (pos - i) * (v[j] - v[i]);
}

// Metres per CRS linear unit for a projected CRS; 0 for geographic/unknown.
double MetresPerUnit(const std::string& crs_wkt) {
  if (crs_wkt.empty()) return 0;
  OGRSpatialReference srs;
  if (srs.importFromWkt(crs_wkt.c_str()) != OGRERR_NONE) return 0;
  if (!srs.IsProjected()) return 0;
  return srs.GetLinearUnits();
}

nlohmann::json Num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

cv::Mat ToBgr(const cv::Mat& m) {
  if (m.channels() == 3) return m;
  cv::Mat out;
  cv::cvtColor(m, out, cv::COLOR_GRAY2BGR);
  return out;
}

cv::Mat FitPanel(const cv::Mat& m, int max_px) {
  const double s = std::min(1.0, double(max_px) / std::max(m.cols, m.rows));
  if (s >= 1.0) return m;
  cv::Mat out;
  cv::resize(m, out, cv::Size(std::max(1, int(m.cols * s)), std::max(1, int(m.rows * s))), 0, 0,
             cv::INTER_AREA);
  return out;
}

void WriteDiffFigure(const std::string& path, int panel_max_px, const cv::Mat& reference,
                     const cv::Mat& reference_valid, const cv::Mat& registered,
                     const cv::Mat& registered_valid) {
  const cv::Mat both = reference_valid & registered_valid;
  cv::Mat diff;
  cv::absdiff(GrayOf(reference), GrayOf(registered), diff);
  cv::Mat diff_colour;
  // Scale x2 so that small differences are visible; invalid pixels black.
  diff.convertTo(diff, CV_8U, 2.0);
  cv::applyColorMap(diff, diff_colour, cv::COLORMAP_INFERNO);
  diff_colour.setTo(cv::Scalar::all(0), both == 0);
  cv::Mat reg = ToBgr(registered).clone();
  reg.setTo(cv::Scalar(60, 0, 60), registered_valid == 0);  // dark magenta: no data
  const std::vector<std::pair<cv::Mat, std::string>> panels = {
      {FitPanel(ToBgr(reference), panel_max_px), "reference"},
      {FitPanel(reg, panel_max_px), "registered mosaic"},
      {FitPanel(diff_colour, panel_max_px), "|difference| x2"}};
  const int gap = 8, label_h = 28;
  int width = gap, height = 0;
  for (const auto& p : panels) {
    width += p.first.cols + gap;
    height = std::max(height, p.first.rows);
  }
  cv::Mat canvas(height + label_h + gap, width, CV_8UC3, cv::Scalar::all(255));
  int x = gap;
  for (const auto& p : panels) {
    p.first.copyTo(canvas(cv::Rect(x, label_h, p.first.cols, p.first.rows)));
    cv::putText(canvas, p.second, {x, label_h - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.6,
                cv::Scalar::all(0), 1, cv::LINE_AA);
    x += p.first.cols + gap;
  }
  WriteImageAtomic(path, canvas);
}

// Gaussian weight over DFT frequencies (cycles/px), sigma `sigma_f`, in the
// unshifted DFT layout; normalised to sum 1.
cv::Mat SpectralWeight(int n, double sigma_f) {
  cv::Mat w(n, n, CV_64F);
  for (int y = 0; y < n; ++y) {
    const double fy = (y <= n / 2 ? y : y - n) / double(n);
    for (int x = 0; x < n; ++x) {
      const double fx = (x <= n / 2 ? x : x - n) / double(n);
      w.at<double>(y, x) = std::exp(-(fx * fx + fy * fy) / (2 * sigma_f * sigma_f));
    }
  }
  return w / cv::sum(w)[0];
}

// Phase correlation (Kuglin & Hines 1975) with the normalised cross-power
// spectrum weighted by a Gaussian over frequency: the frequencies where an
// 8-bit, interpolated image holds mostly noise no longer dominate, and the
// correlation peak becomes a Gaussian whose sub-pixel position a 3-point
// log-parabola fit recovers. Measured on 64 px patches of textured 8-bit
// images with a known (3.3, 2.6) px shift: errors ~0.03 px, against ~0.3 px
// for cv::phaseCorrelate (whose centroid refinement suffers from the
// unweighted noisy high frequencies). Returns the displacement d of b's
// content relative to a's (b(x) ~ a(x - d)); `response` is the peak height
// relative to a perfect match (1).
cv::Point2d WeightedPhaseCorrelate(const cv::Mat& a, const cv::Mat& b, const cv::Mat& window,
                                   const cv::Mat& weight, double* response) {
  const int n = a.rows;
  cv::Mat fa, fb, c;
  cv::dft(a.mul(window), fa, cv::DFT_COMPLEX_OUTPUT);
  cv::dft(b.mul(window), fb, cv::DFT_COMPLEX_OUTPUT);
  cv::mulSpectrums(fb, fa, c, 0, /*conjB=*/true);
  for (int y = 0; y < n; ++y) {
    cv::Vec2d* pc = c.ptr<cv::Vec2d>(y);
    const double* pw = weight.ptr<double>(y);
    for (int x = 0; x < n; ++x) {
      const double m = std::hypot(pc[x][0], pc[x][1]);
      pc[x] = m > 0 ? pc[x] * (pw[x] / m) : cv::Vec2d(0, 0);
    }
  }
  cv::Mat r;
  cv::idft(c, r, cv::DFT_REAL_OUTPUT);  // unscaled: perfect match peaks at 1
  cv::Point peak;
  double peak_value = 0;
  cv::minMaxLoc(r, nullptr, &peak_value, nullptr, &peak);
  auto at = [&](int y, int x) { return r.at<double>((y + n) % n, (x + n) % n); };
  auto vertex = [](double l, double c0, double rr) {
    if (l > 0 && c0 > 0 && rr > 0) {  // Gaussian peak: fit on logarithms
      l = std::log(l);
      c0 = std::log(c0);
      rr = std::log(rr);
    }
    const double d = l - 2 * c0 + rr;
    return d < 0 ? std::clamp(0.5 * (l - rr) / d, -0.5, 0.5) : 0.0;
  };
  double dx = peak.x + vertex(at(peak.y, peak.x - 1), peak_value, at(peak.y, peak.x + 1));
  double dy = peak.y + vertex(at(peak.y - 1, peak.x), peak_value, at(peak.y + 1, peak.x));
  if (dx > n / 2.0) dx -= n;
  if (dy > n / 2.0) dy -= n;
  *response = peak_value;
  return {dx, dy};
}

}  // namespace

namespace {

struct ShiftPatch {
  cv::Rect rect;
  double texture;
};

// Textured patches fully valid in both images (counts into `st`).
std::vector<ShiftPatch> TexturedPatches(const LocalShiftOptions& options, const cv::Mat& ref_gray,
                                        const cv::Mat& both, LocalShiftStats* st) {
  const int p = options.patch_px;
  std::vector<ShiftPatch> cands;
  for (int y = 0; y + p <= ref_gray.rows; y += options.step_px) {
    for (int x = 0; x + p <= ref_gray.cols; x += options.step_px) {
      const cv::Rect r(x, y, p, p);
      if (cv::countNonZero(both(r)) != p * p) continue;
      ++st->patches_candidate;
      cv::Scalar mean, sd;
      cv::meanStdDev(ref_gray(r), mean, sd);
      if (sd[0] < options.min_texture_std) continue;
      ++st->patches_textured;
      cands.push_back({r, sd[0]});
    }
  }
  return cands;
}

// Phase correlation of the most textured max_patches of `cands`; fills the
// shift statistics of `st`.
void MeasurePatches(const LocalShiftOptions& options, const cv::Mat& ref_gray,
                    const cv::Mat& reg_gray, const cv::Mat& both, std::vector<ShiftPatch> cands,
                    const GeoTransform* reference_gt, LocalShiftStats* out) {
  LocalShiftStats& st = *out;
  const int p = options.patch_px;
  std::sort(cands.begin(), cands.end(),
            [](const ShiftPatch& a, const ShiftPatch& b) { return a.texture > b.texture; });
  if (int(cands.size()) > options.max_patches) cands.resize(options.max_patches);

  cv::Mat window;
  cv::createHanningWindow(window, {p, p}, CV_64F);
  const cv::Mat weight = SpectralWeight(p, options.spectral_sigma);
  std::vector<double> dx, dy, mag, mag_m;
  for (const auto& c : cands) {
    cv::Mat a, b;
    ref_gray(c.rect).convertTo(a, CV_64F);
    reg_gray(c.rect).convertTo(b, CV_64F);
    double response = 0;
    cv::Point2d d = WeightedPhaseCorrelate(a, b, window, weight, &response);
    if (!(response >= options.min_response)) continue;
    if (std::abs(d.x) > p / 4.0 || std::abs(d.y) > p / 4.0) continue;
    // Second pass on the mosaic patch moved by the whole-pixel part: the
    // window biases large shifts towards zero; a residual below 1 px is
    // measured without that bias (and without interpolation).
    const cv::Point whole(int(std::lround(d.x)), int(std::lround(d.y)));
    const cv::Rect moved = c.rect + whole;
    if (whole != cv::Point(0, 0) && (moved & cv::Rect(0, 0, both.cols, both.rows)) == moved &&
        cv::countNonZero(both(moved)) == p * p) {
      reg_gray(moved).convertTo(b, CV_64F);
      double r2 = 0;
      const cv::Point2d rest = WeightedPhaseCorrelate(a, b, window, weight, &r2);
      if (r2 >= options.min_response && std::abs(rest.x) < 1 && std::abs(rest.y) < 1)
        d = cv::Point2d(whole) + rest;
    }
    st.samples.push_back({cv::Point2d(c.rect.x + p / 2.0, c.rect.y + p / 2.0), d});
    dx.push_back(d.x);
    dy.push_back(d.y);
    mag.push_back(std::hypot(d.x, d.y));
    if (reference_gt) {
      const auto& g = *reference_gt;
      mag_m.push_back(std::hypot(g[1] * d.x + g[2] * d.y, g[4] * d.x + g[5] * d.y));
    }
  }
  st.patches_used = int(mag.size());
  if (mag.empty()) {
    st.median_px = st.p90_px = st.mean_dx_px = st.mean_dy_px =
        std::numeric_limits<double>::quiet_NaN();
    return;
  }
  st.median_px = Percentile(mag, 0.5);
  st.p90_px = Percentile(mag, 0.9);
  for (size_t i = 0; i < dx.size(); ++i) {
    st.mean_dx_px += dx[i] / dx.size();
    st.mean_dy_px += dy[i] / dy.size();
  }
  if (reference_gt) {
    const auto& g = *reference_gt;
    st.metric = true;
    st.median_m = Percentile(mag_m, 0.5);
    st.p90_m = Percentile(mag_m, 0.9);
    st.mean_east_m = g[1] * st.mean_dx_px + g[2] * st.mean_dy_px;
    st.mean_north_m = g[4] * st.mean_dx_px + g[5] * st.mean_dy_px;
  }
}

cv::Mat BothValid(const cv::Mat& reference, const cv::Mat& reference_valid,
                  const cv::Mat& registered_valid) {
  const cv::Mat all(reference.size(), CV_8UC1, cv::Scalar(255));
  return (reference_valid.empty() ? all : (reference_valid != 0)) &
         (registered_valid.empty() ? all : (registered_valid != 0));
}

}  // namespace

LocalShiftStats MeasureLocalShifts(const LocalShiftOptions& options, const cv::Mat& reference,
                                   const cv::Mat& reference_valid, const cv::Mat& registered,
                                   const cv::Mat& registered_valid,
                                   const GeoTransform* reference_gt) {
  LocalShiftStats st;
  const cv::Mat ref_gray = GrayOf(reference), reg_gray = GrayOf(registered);
  const cv::Mat both = BothValid(reference, reference_valid, registered_valid);
  std::vector<ShiftPatch> cands = TexturedPatches(options, ref_gray, both, &st);
  MeasurePatches(options, ref_gray, reg_gray, both, std::move(cands), reference_gt, &st);
  return st;
}

namespace {

// Least-squares 2-D similarity q ~ s R p + t over the flagged samples
// (Umeyama 1991); false when fewer than 3 or (nearly) collinear.
bool FitSimilarity2d(const std::vector<Eigen::Vector2d>& p, const std::vector<Eigen::Vector2d>& q,
                     const std::vector<char>& use, double min_spread,
                     Eigen::Matrix<double, 2, 3>* q_from_p) {
  const int n = int(std::count(use.begin(), use.end(), 1));
  if (n < 3) return false;
  Eigen::Matrix2Xd src(2, n), dst(2, n);
  for (size_t i = 0, k = 0; i < p.size(); ++i)
    if (use[i]) {
      src.col(k) = p[i];
      dst.col(k++) = q[i];
    }
  const Eigen::Matrix2Xd centred = src.colwise() - src.rowwise().mean();
  const Eigen::Matrix2d cov = centred * centred.transpose() / double(n);
  if (Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d>(cov).eigenvalues()(0) <
      min_spread * min_spread)
    return false;
  const Eigen::Matrix3d T = Eigen::umeyama(src, dst, true);
  *q_from_p = T.topRows<2>();
  return true;
}

}  // namespace

namespace {

using Affine2d = Eigen::Matrix<double, 2, 3>;

// The reference geotransform, or for a plain reference pixels with +y up.
GeoTransform MapGeoTransform(const GeoTransform* reference_gt) {
  return reference_gt ? *reference_gt : GeoTransform{0, 1, 0, 0, 0, -1};
}

Eigen::Vector2d ToMap(const GeoTransform& t, const cv::Point2d& x) {
  return {t[0] + t[1] * x.x + t[2] * x.y, t[3] + t[4] * x.x + t[5] * x.y};
}

double UnitPerPixel(const GeoTransform& t) {
  return std::sqrt(std::abs(t[1] * t[5] - t[2] * t[4]));
}

// a o b (apply b first).
Affine2d Compose(const Affine2d& a, const Affine2d& b) {
  Affine2d c;
  c.leftCols<2>() = a.leftCols<2>() * b.leftCols<2>();
  c.col(2) = a.leftCols<2>() * b.col(2) + a.col(2);
  return c;
}

// Scale, rotation and the translation at centroid `c` of `T` into `g`.
void SetParameters(const Affine2d& T, const Eigen::Vector2d& c, GlobalSimilarity* g) {
  const Eigen::Matrix2d sR = T.leftCols<2>();
  g->scale = std::sqrt(sR.determinant());
  g->scale_ppm = (g->scale - 1) * 1e6;
  g->rotation_deg = std::atan2(sR(1, 0), sR(0, 0)) * 180.0 / M_PI;
  const Eigen::Vector2d t = sR * c + T.col(2) - c;
  g->centroid_east_m = c.x();
  g->centroid_north_m = c.y();
  g->translation_east_m = t.x();
  g->translation_north_m = t.y();
  for (int i = 0; i < 6; ++i) g->mosaic_from_reference[i] = T(i / 3, i % 3);
}

Affine2d TransformOf(const GlobalSimilarity& g) {
  Affine2d T;
  for (int i = 0; i < 6; ++i) T(i / 3, i % 3) = g.mosaic_from_reference[i];
  return T;
}

// `image` (reference grid) resampled so that out(P) = image(T(P)) for map
// points P: undoes the similarity T. Validity by nearest neighbour, eroded
// by one pixel so that no bilinear sample touches invalid pixels.
void WarpBySimilarity(const cv::Mat& image, const cv::Mat& valid, const GeoTransform& gt,
                      const Affine2d& T, cv::Mat* out, cv::Mat* out_valid) {
  // Pixel -> map -> T -> pixel, as one affine map of pixel coordinates.
  Affine2d map_from_px, px_from_map;
  map_from_px << gt[1], gt[2], gt[0], gt[4], gt[5], gt[3];
  const Eigen::Matrix2d inv = map_from_px.leftCols<2>().inverse();
  px_from_map.leftCols<2>() = inv;
  px_from_map.col(2) = -inv * map_from_px.col(2);
  // GDAL pixel coordinates have (0, 0) at the corner; OpenCV's at the centre.
  Affine2d cv_from_gdal, gdal_from_cv;
  cv_from_gdal << 1, 0, -0.5, 0, 1, -0.5;
  gdal_from_cv << 1, 0, 0.5, 0, 1, 0.5;
  const Affine2d A =
      Compose(cv_from_gdal, Compose(px_from_map, Compose(T, Compose(map_from_px, gdal_from_cv))));
  const cv::Mat M =
      (cv::Mat_<double>(2, 3) << A(0, 0), A(0, 1), A(0, 2), A(1, 0), A(1, 1), A(1, 2));
  cv::warpAffine(image, *out, M, image.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT);
  const cv::Mat v = valid.empty() ? cv::Mat(image.size(), CV_8U, cv::Scalar(255)) : valid;
  cv::warpAffine(v, *out_valid, M, image.size(), cv::INTER_NEAREST | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::erode(*out_valid, *out_valid, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_CONSTANT,
            cv::Scalar(0));
}

cv::Mat Decimate(const cv::Mat& image, int f) {
  cv::Mat out;
  cv::resize(image, out, cv::Size(std::max(1, image.cols / f), std::max(1, image.rows / f)), 0, 0,
             cv::INTER_AREA);
  return out;
}

// Valid where every averaged pixel was valid.
cv::Mat DecimateValid(const cv::Mat& valid, cv::Size full, int f) {
  if (valid.empty())
    return cv::Mat(Decimate(cv::Mat(full, CV_8U), f).size(), CV_8U, cv::Scalar(255));
  return Decimate((valid != 0), f) == 255;
}

}  // namespace

GlobalSimilarity FitGlobalSimilarity(const SimilarityFitOptions& options,
                                     const LocalShiftStats& shifts,
                                     const GeoTransform* reference_gt) {
  GlobalSimilarity g;
  g.metric = reference_gt != nullptr;
  g.absolute_median_shift_m = g.metric ? shifts.median_m : shifts.median_px;
  const GeoTransform gt = MapGeoTransform(reference_gt);
  const double unit = UnitPerPixel(gt);
  const size_t n = shifts.samples.size();
  std::vector<Eigen::Vector2d> p(n), q(n);
  for (size_t i = 0; i < n; ++i) {
    p[i] = ToMap(gt, shifts.samples[i].centre_px);
    q[i] = ToMap(gt, shifts.samples[i].centre_px + shifts.samples[i].shift_px);
  }
  // 1. Fit, reject beyond the robust threshold, refit until stable.
  std::vector<char> use(n, 1);
  std::vector<double> residual(n);
  Affine2d T;
  for (int round = 0;; ++round) {
    if (!FitSimilarity2d(p, q, use, 0.5 * unit, &T)) return g;
    std::vector<double> used;
    for (size_t i = 0; i < n; ++i) {
      residual[i] = (T.leftCols<2>() * p[i] + T.col(2) - q[i]).norm();
      if (use[i]) used.push_back(residual[i]);
    }
    if (round == options.rounds) break;
    const double threshold = std::max(options.reject_sigmas * 1.4826 * Percentile(used, 0.5),
                                      options.min_reject_px * unit);
    std::vector<char> next(n);
    for (size_t i = 0; i < n; ++i) next[i] = residual[i] <= threshold;
    if (next == use) break;
    use = next;
  }
  // 2. Parameters and residuals of the final fit.
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  std::vector<double> used;
  for (size_t i = 0; i < n; ++i)
    if (use[i]) {
      c += p[i];
      used.push_back(residual[i]);
    }
  c /= double(used.size());
  g.fitted = true;
  SetParameters(T, c, &g);
  g.points_used = int(used.size());
  g.points_rejected = int(n) - g.points_used;
  g.residual_rms_m = Rms(used);
  g.residual_median_m = Percentile(used, 0.5);
  g.residual_rms_px = g.residual_rms_m / unit;
  g.residual_median_px = g.residual_median_m / unit;
  g.levels = {1};
  return g;
}

GlobalSimilarity MeasureGlobalSimilarity(const SimilarityFitOptions& options,
                                         const LocalShiftOptions& shift_options,
                                         const cv::Mat& reference, const cv::Mat& reference_valid,
                                         const cv::Mat& registered, const cv::Mat& registered_valid,
                                         const GeoTransform* reference_gt,
                                         const LocalShiftStats& full_resolution) {
  const GeoTransform gt = MapGeoTransform(reference_gt);
  Affine2d total;
  total << 1, 0, 0, 0, 1, 0;
  std::vector<int> levels;
  // 1. Coarse levels, each on the mosaic warped by the similarity so far.
  for (int f : options.coarse_factors) {
    cv::Mat warped = registered, warped_valid = registered_valid;
    if (!levels.empty())
      WarpBySimilarity(registered, registered_valid, gt, total, &warped, &warped_valid);
    GeoTransform coarse_gt = gt;
    for (int i : {1, 2, 4, 5}) coarse_gt[i] *= f;
    LocalShiftOptions coarse_options = shift_options;  // overlapping patches: more samples
    coarse_options.step_px = std::max(1, shift_options.patch_px / 2);
    const LocalShiftStats st = MeasureLocalShifts(
        coarse_options, Decimate(reference, f), DecimateValid(reference_valid, reference.size(), f),
        Decimate(warped, f), DecimateValid(warped_valid, reference.size(), f), &coarse_gt);
    const GlobalSimilarity level = FitGlobalSimilarity(options, st, &coarse_gt);
    if (!level.fitted || level.points_used < options.min_level_points) continue;
    total = Compose(total, TransformOf(level));
    levels.push_back(f);
  }
  // 2. Full resolution: the shifts already measured, or those left after
  // the coarse similarity.
  GlobalSimilarity g;
  if (levels.empty()) {
    g = FitGlobalSimilarity(options, full_resolution, reference_gt);
  } else {
    cv::Mat warped, warped_valid;
    WarpBySimilarity(registered, registered_valid, gt, total, &warped, &warped_valid);
    const LocalShiftStats st =
        MeasureLocalShifts(shift_options, reference, reference_valid, warped, warped_valid, &gt);
    g = FitGlobalSimilarity(options, st, &gt);
    if (!g.fitted) return g;  // residual field unusable
    SetParameters(Compose(total, TransformOf(g)),
                  Eigen::Vector2d(g.centroid_east_m, g.centroid_north_m), &g);
    // Each patch's whole displacement: the coarse warp (a search aid) plus
    // the shift measured on the warped mosaic.
    std::vector<double> whole;
    for (const PatchShift& x : st.samples) {
      const Eigen::Vector2d p = ToMap(gt, x.centre_px), q = ToMap(gt, x.centre_px + x.shift_px);
      whole.push_back((total.leftCols<2>() * q + total.col(2) - p).norm());
    }
    g.absolute_median_shift_m = Percentile(whole, 0.5);
  }
  g.metric = reference_gt != nullptr;
  if (levels.empty())
    g.absolute_median_shift_m = g.metric ? full_resolution.median_m : full_resolution.median_px;
  levels.push_back(1);
  g.levels = levels;
  return g;
}

HeightShiftStats MeasureLocalShiftsByHeight(const LocalShiftOptions& options,
                                            const cv::Mat& reference,
                                            const cv::Mat& reference_valid,
                                            const cv::Mat& registered,
                                            const cv::Mat& registered_valid, const cv::Mat& heights,
                                            double threshold_m, const GeoTransform* reference_gt) {
  EVORTHO_CHECK(heights.type() == CV_64F && heights.size() == reference.size());
  HeightShiftStats hs;
  hs.measured = true;
  hs.threshold_m = threshold_m;
  const cv::Mat ref_gray = GrayOf(reference), reg_gray = GrayOf(registered);
  const cv::Mat both = BothValid(reference, reference_valid, registered_valid);
  std::vector<double> all;
  for (int r = 0; r < heights.rows; ++r) {
    const double* h = heights.ptr<double>(r);
    const uchar* v = reference_valid.empty() ? nullptr : reference_valid.ptr<uchar>(r);
    for (int c = 0; c < heights.cols; ++c)
      if (std::isfinite(h[c]) && (!v || v[c])) all.push_back(h[c]);
  }
  hs.ground_m = Percentile(all, 0.5);
  LocalShiftStats counts;
  const std::vector<ShiftPatch> cands = TexturedPatches(options, ref_gray, both, &counts);
  std::vector<ShiftPatch> elevated, rest;
  std::vector<double> ph;
  for (const auto& c : cands) {
    ph.clear();
    for (int r = c.rect.y; r < c.rect.y + c.rect.height; ++r) {
      const double* h = heights.ptr<double>(r);
      for (int k = c.rect.x; k < c.rect.x + c.rect.width; ++k)
        if (std::isfinite(h[k])) ph.push_back(h[k]);
    }
    if (ph.empty()) {
      ++hs.patches_no_height;
      continue;
    }
    (Percentile(ph, 0.5) > hs.ground_m + threshold_m ? elevated : rest).push_back(c);
  }
  for (auto* group : {&elevated, &rest}) {
    LocalShiftStats& st = group == &elevated ? hs.elevated : hs.rest;
    st.patches_candidate = st.patches_textured = int(group->size());
    MeasurePatches(options, ref_gray, reg_gray, both, std::move(*group), reference_gt, &st);
  }
  return hs;
}

EvalSummary Evaluate(const EvalOptions& options, const EvalRaster& mosaic,
                     const EvalRaster& reference, const RasterInfo* mosaic_info,
                     const RasterInfo* reference_info) {
  std::string why;
  if (!options.Check(&why)) throw Error("bad evaluation options: " + why);
  Timer timer;
  EvalSummary s;
  s.mosaic_path = mosaic.path;
  s.reference_path = reference.path;
  s.mosaic_decimation = mosaic.decimation;
  RegistrationOptions ro = options.registration;
  if (!options.method_given) {
    ro.method = (mosaic.georeferenced && reference.georeferenced) ? RegistrationMethod::kGeo
                                                                  : RegistrationMethod::kAuto;
  }
  s.method = ro.method;

  // Match channels. A gray mosaic against a colour reference is expanded to
  // three equal channels, as cv2.imread(IMREAD_COLOR) does in the seeds'
  // scripts, so "PSNR colour" also charges the missing colour; a colour
  // mosaic against a gray reference is compared in gray.
  EvalRaster m = mosaic, r = reference;
  if (m.image.channels() == 1 && r.image.channels() == 3) {
    cv::cvtColor(m.image, m.image, cv::COLOR_GRAY2BGR);
  } else if (m.image.channels() == 3 && r.image.channels() == 1) {
    m.image = GrayOf(m.image);
  }

  s.registration = Register(ro, m, r, mosaic_info, reference_info);
  if (!s.registration.ok) {
    s.status = "registration_failed";
    s.reason = s.registration.failure_reason;
    s.seconds = timer.ElapsedSeconds();
    return s;
  }
  cv::Mat registered, registered_valid;
  WarpToReference(s.registration, m, &registered, &registered_valid);
  s.registration.mosaic_x.release();
  s.registration.mosaic_y.release();

  s.metrics = ComputeImageMetrics(options.ssim, r.image, r.valid, registered, registered_valid);
  if (s.metrics.valid_pixels == 0) {
    s.status = "registration_failed";
    s.reason = "no pixel is valid in both the registered mosaic and the reference";
    s.seconds = timer.ElapsedSeconds();
    return s;
  }
  GeoTransform metric_gt;
  const GeoTransform* gt = nullptr;
  if (r.georeferenced) {
    const double k = MetresPerUnit(r.crs_wkt);
    if (k > 0) {
      for (int i = 0; i < 6; ++i) metric_gt[i] = r.geotransform[i] * k;
      gt = &metric_gt;
      s.reference_gsd_m =
          std::sqrt(std::abs(metric_gt[1] * metric_gt[5] - metric_gt[2] * metric_gt[4]));
    }
  }
  s.shifts = MeasureLocalShifts(options.shifts, r.image, r.valid, registered, registered_valid, gt);
  s.similarity = MeasureGlobalSimilarity(options.similarity, options.shifts, r.image, r.valid,
                                         registered, registered_valid, gt, s.shifts);
  if (!options.dsm_ref_path.empty()) {
    if (!r.georeferenced)
      throw Error("a reference DSM needs a georeferenced reference raster", r.path, "dsm_ref");
    const cv::Mat heights =
        WarpBandToGrid(options.dsm_ref_path, 1, r.geotransform, r.crs_wkt, r.image.size());
    if (cv::countNonZero(heights == heights) == 0)
      throw Error("the reference DSM does not cover the reference raster", options.dsm_ref_path);
    s.shifts_by_height =
        MeasureLocalShiftsByHeight(options.shifts, r.image, r.valid, registered, registered_valid,
                                   heights, options.elevated_threshold_m, gt);
  }
  if (!options.diff_path.empty())
    WriteDiffFigure(options.diff_path, options.diff_panel_max_px, r.image, r.valid, registered,
                    registered_valid);
  if (options.keep_registered) {
    s.registered = registered;
    s.registered_valid = registered_valid;
    s.reference = r.image;
    s.reference_valid = r.valid;
  }
  s.status = "ok";
  s.seconds = timer.ElapsedSeconds();
  LogInfo("eval", Str() << std::fixed << std::setprecision(3) << "PSNR " << s.metrics.psnr_color_db
                        << " dB (gray " << s.metrics.psnr_gray_db << "), SSIM " << s.metrics.ssim
                        << ", coverage " << 100 * s.metrics.coverage << " %, "
                        << s.shifts.patches_used << " shift patches, " << s.seconds << " s");
  return s;
}

EvalSummary EvaluateFiles(const EvalOptions& options, const std::string& mosaic_path,
                          const std::string& reference_path) {
  Timer timer;
  const RasterInfo mi = ReadRasterInfo(mosaic_path);
  const RasterInfo ri = ReadRasterInfo(reference_path);
  const bool both_geo =
      mi.has_geotransform && !mi.crs_wkt.empty() && ri.has_geotransform && !ri.crs_wkt.empty();
  const RegistrationMethod method =
      options.method_given ? options.registration.method
                           : (both_geo ? RegistrationMethod::kGeo : RegistrationMethod::kAuto);
  // One scale for both (docs/evaluation.md "Bit depth"): two 16-bit rasters
  // are mapped from the reference's value range, a 16-bit one beside an
  // 8-bit one by 1/257.
  const bool both16 = mi.cv_depth == CV_16U && ri.cv_depth == CV_16U;
  const ValueRange16 range16 = both16 ? ValidValueRange16(reference_path) : ValueRange16();
  const std::string value_scale =
      both16
          ? std::string(Str() << "16-bit mosaic and reference mapped from the reference's range ["
                              << range16.lo << ", " << range16.hi << "] to 0..255")
      : mi.cv_depth == CV_16U ? std::string("16-bit mosaic / 257, 8-bit reference")
      : ri.cv_depth == CV_16U ? std::string("8-bit mosaic, 16-bit reference / 257")
                              : std::string("8-bit");
  const EvalRaster reference = ReadEvalRaster(reference_path, {}, 1, range16);
  EvalRaster mosaic;
  if (method == RegistrationMethod::kGeo) {
    if (!both_geo)
      throw Error("--geo needs both rasters georeferenced (geotransform and CRS)",
                  mi.has_geotransform && !mi.crs_wkt.empty() ? reference_path : mosaic_path);
    cv::Rect window;
    int decimation = 1;
    if (!GeoWindowOfMosaic(mi, ri, &window, &decimation)) {
      EvalSummary s;
      s.status = "registration_failed";
      s.reason = "the mosaic and the reference do not overlap";
      s.mosaic_path = mosaic_path;
      s.reference_path = reference_path;
      s.method = method;
      s.seconds = timer.ElapsedSeconds();
      return s;
    }
    LogInfo("eval", Str() << "reading mosaic window " << window.width << "x" << window.height
                          << " at decimation " << decimation);
    mosaic = ReadEvalRaster(mosaic_path, window, decimation, range16);
  } else {
    mosaic = ReadEvalRaster(mosaic_path, {}, 1, range16);
  }
  EvalOptions o = options;
  o.method_given = true;
  o.registration.method = method;
  EvalSummary s = Evaluate(o, mosaic, reference, &mi, &ri);
  s.value_scale = value_scale;
  s.seconds = timer.ElapsedSeconds();
  return s;
}

namespace {

// Units follow `metric`: "_m" fields are in reference pixels (+y up) when the
// reference has no projected CRS, and "units" says which.
nlohmann::json GlobalSimilarityToJson(const GlobalSimilarity& g) {
  nlohmann::json j = {{"fitted", g.fitted},
                      {"what", "reference -> mosaic, fitted to the local shifts; absolute"},
                      {"units", g.metric ? "m" : "px"},
                      {"points_used", g.points_used},
                      {"points_rejected", g.points_rejected},
                      {"absolute_median_shift_m", Num(g.absolute_median_shift_m)}};
  if (!g.fitted) return j;
  j["scale"] = g.scale;
  j["scale_ppm"] = g.scale_ppm;
  j["rotation_deg"] = g.rotation_deg;
  j["translation_east_m"] = g.translation_east_m;
  j["translation_north_m"] = g.translation_north_m;
  j["centroid_east_m"] = g.centroid_east_m;
  j["centroid_north_m"] = g.centroid_north_m;
  j["residual_rms_m"] = g.residual_rms_m;
  j["residual_median_m"] = g.residual_median_m;
  j["residual_rms_px"] = g.residual_rms_px;
  j["residual_median_px"] = g.residual_median_px;
  j["mosaic_from_reference"] = g.mosaic_from_reference;
  j["levels"] = g.levels;
  return j;
}

void WriteSimilarityText(const GlobalSimilarity& g, std::ostream& o) {
  const char* u = g.metric ? " m" : " px";
  o << "Reference -> mosaic similarity (absolute, from the local shifts): ";
  if (!g.fitted) {
    o << "not fitted (fewer than 3 patches not on one line)\n";
    return;
  }
  o << g.points_used << " patches (" << g.points_rejected << " rejected";
  if (g.levels.size() > 1) {
    o << "; coarse to fine at decimation";
    for (int f : g.levels) o << " " << f;
  }
  o << ")\n"
    << std::setprecision(6) << "  scale " << g.scale << " (" << std::setprecision(0) << g.scale_ppm
    << " ppm), rotation " << std::setprecision(4) << g.rotation_deg << " deg, translation east "
    << g.translation_east_m << u << ", north " << g.translation_north_m << u
    << " (at the patch centroid)\n"
    << "  median shift before any fit " << g.absolute_median_shift_m << u
    << "; residual after the similarity RMS " << g.residual_rms_m << u << ", median "
    << g.residual_median_m << u << " (" << std::setprecision(3) << g.residual_rms_px << ", "
    << g.residual_median_px << " px)\n";
}

}  // namespace

nlohmann::json EvalSummaryToJson(const EvalSummary& s) {
  nlohmann::json j;
  j["status"] = s.status;
  if (!s.ok()) j["reason"] = s.reason;
  j["mosaic"] = s.mosaic_path;
  j["reference"] = s.reference_path;
  j["registration"]["method"] = RegistrationMethodName(s.method);
  if (!s.value_scale.empty()) j["value_scale"] = s.value_scale;
  const auto& reg = s.registration;
  if (s.ok()) {
    if (reg.has_homography) {
      nlohmann::json h = nlohmann::json::array();
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) h.push_back(reg.reference_from_mosaic(i, k));
      j["registration"]["reference_from_mosaic"] = h;
    }
    if (s.method == RegistrationMethod::kPoints) {
      j["registration"]["rms_px"] = Num(reg.rms_px);
      nlohmann::json pts = nlohmann::json::array();
      for (const auto& p : reg.residuals)
        pts.push_back({{"index", p.index + 1},
                       {"line", p.line},
                       {"residual_px", Num(p.residual_px)},
                       {"leave_one_out_px", Num(p.leave_one_out_px)},
                       {"suspect", p.suspect}});
      j["registration"]["points"] = pts;
    }
    if (s.method == RegistrationMethod::kAuto) {
      j["registration"]["matches"] = reg.matches;
      j["registration"]["inliers"] = reg.inliers;
      j["registration"]["rms_px"] = Num(reg.rms_px);
    }
    if (s.mosaic_decimation > 1) j["registration"]["mosaic_decimation"] = s.mosaic_decimation;
    j["registration"]["notes"] = reg.notes;
    const auto& m = s.metrics;
    j["metrics"] = {{"psnr_color_db", Num(m.psnr_color_db)},
                    {"psnr_gray_db", Num(m.psnr_gray_db)},
                    {"ssim", Num(m.ssim)},
                    {"nonzero_pixels", m.nonzero_pixels},
                    {"nonzero_pixels_m", m.nonzero_pixels * 1e-6},
                    {"valid_pixels", m.valid_pixels},
                    {"reference_valid_pixels", m.reference_valid_pixels},
                    {"coverage", Num(m.coverage)},
                    {"mse_color", Num(m.mse_color)},
                    {"mse_gray", Num(m.mse_gray)},
                    {"ssim_pixels", m.ssim_pixels}};
    const auto& sh = s.shifts;
    nlohmann::json js = {{"patches_candidate", sh.patches_candidate},
                         {"patches_textured", sh.patches_textured},
                         {"patches_used", sh.patches_used},
                         {"median_px", Num(sh.median_px)},
                         {"p90_px", Num(sh.p90_px)},
                         {"mean_dx_px", Num(sh.mean_dx_px)},
                         {"mean_dy_px", Num(sh.mean_dy_px)}};
    if (sh.metric) {
      js["median_m"] = Num(sh.median_m);
      js["p90_m"] = Num(sh.p90_m);
      js["mean_east_m"] = Num(sh.mean_east_m);
      js["mean_north_m"] = Num(sh.mean_north_m);
    }
    j["local_shifts"] = js;
    j["similarity"] = GlobalSimilarityToJson(s.similarity);
    const auto& hs = s.shifts_by_height;
    if (hs.measured) {
      auto group = [](const LocalShiftStats& g) {
        nlohmann::json o = {{"patches_textured", g.patches_textured},
                            {"patches_used", g.patches_used},
                            {"median_px", Num(g.median_px)},
                            {"p90_px", Num(g.p90_px)}};
        if (g.metric) {
          o["median_m"] = Num(g.median_m);
          o["p90_m"] = Num(g.p90_m);
        }
        return o;
      };
      j["local_shifts_by_height"] = {{"ground_m", Num(hs.ground_m)},
                                     {"threshold_m", hs.threshold_m},
                                     {"patches_no_height", hs.patches_no_height},
                                     {"elevated", group(hs.elevated)},
                                     {"rest", group(hs.rest)}};
    }
    if (s.reference_gsd_m > 0) j["reference_gsd_m"] = s.reference_gsd_m;
  }
  j["seconds"] = s.seconds;
  return j;
}

std::string EvalSummaryText(const EvalSummary& s) {
  std::ostringstream o;
  o << std::fixed;
  o << "mosaic:       " << s.mosaic_path << "\n"
    << "reference:    " << s.reference_path << "\n"
    << "registration: " << RegistrationMethodName(s.method);
  if (s.mosaic_decimation > 1)
    o << " (mosaic averaged " << s.mosaic_decimation << "x" << s.mosaic_decimation << ")";
  o << "\n";
  if (!s.value_scale.empty() && s.value_scale != "8-bit")
    o << "values:       " << s.value_scale << "\n";
  if (!s.ok()) {
    o << "status:       " << s.status << ": " << s.reason << "\n";
    return o.str();
  }
  const auto& reg = s.registration;
  if (s.method == RegistrationMethod::kPoints) {
    o << std::setprecision(2) << "  point  line  residual [px]  leave-one-out [px]\n";
    for (const auto& p : reg.residuals)
      o << "  " << std::setw(5) << p.index + 1 << std::setw(6) << p.line << std::setw(15)
        << p.residual_px << std::setw(20) << p.leave_one_out_px << (p.suspect ? "  <- suspect" : "")
        << "\n";
    o << "  RMS " << reg.rms_px << " px\n";
  }
  if (s.method == RegistrationMethod::kAuto)
    o << "  " << reg.matches << " matches, " << reg.inliers << " inliers, RMS "
      << std::setprecision(2) << reg.rms_px << " px\n";
  for (const auto& n : reg.notes) o << "  note: " << n << "\n";
  const auto& m = s.metrics;
  auto db = [](double v) {
    return std::isfinite(v) ? (Str() << std::fixed << std::setprecision(2) << v).str()
                            : std::string("inf");
  };
  o << std::setprecision(4);
  o << "metric                      value\n"
    << "PSNR colour [dB]            " << db(m.psnr_color_db) << "\n"
    << "PSNR gray [dB]              " << db(m.psnr_gray_db) << "\n"
    << "SSIM                        " << m.ssim << "\n"
    << "Non-zero pixels [M]         " << m.nonzero_pixels * 1e-6 << "\n"
    << "Coverage of reference [%]   " << std::setprecision(2) << 100 * m.coverage << "\n";
  const auto& sh = s.shifts;
  o << "Local shifts: " << sh.patches_used << " of " << sh.patches_textured
    << " textured patches\n";
  if (sh.patches_used > 0) {
    o << std::setprecision(3) << "  median " << sh.median_px << " px, p90 " << sh.p90_px
      << " px, mean (" << sh.mean_dx_px << ", " << sh.mean_dy_px << ") px\n";
    if (sh.metric)
      o << std::setprecision(4) << "  median " << sh.median_m << " m, p90 " << sh.p90_m
        << " m, mean east " << sh.mean_east_m << " m, north " << sh.mean_north_m
        << " m (reference GSD " << s.reference_gsd_m << " m)\n";
  }
  WriteSimilarityText(s.similarity, o);
  const auto& hs = s.shifts_by_height;
  if (hs.measured) {
    o << std::setprecision(2) << "Local shifts by reference height (ground " << hs.ground_m
      << " m, elevated > +" << hs.threshold_m << " m):\n";
    for (const auto* g : {&hs.elevated, &hs.rest}) {
      o << "  " << (g == &hs.elevated ? "elevated" : "rest    ") << ": " << g->patches_used
        << " of " << g->patches_textured << " textured patches";
      if (g->patches_used > 0) {
        o << std::setprecision(3) << ", median " << g->median_px << " px, p90 " << g->p90_px
          << " px";
        if (g->metric)
          o << std::setprecision(4) << " (" << g->median_m << " m, " << g->p90_m << " m)";
      }
      o << "\n";
    }
  }
  return o.str();
}

cv::Rect MostTexturedRegion(const cv::Mat& image, const cv::Mat& valid, int size_px) {
  const cv::Mat gray = GrayOf(image);
  size_px = std::max(1, std::min({size_px, gray.cols, gray.rows}));
  // Work on a copy of at most ~1024 px for speed.
  const double s = std::min(1.0, 1024.0 / std::max(gray.cols, gray.rows));
  cv::Mat g = gray,
          v = valid.empty() ? cv::Mat(gray.size(), CV_8UC1, cv::Scalar(255)) : (valid != 0);
  if (s < 1.0) {
    const cv::Size sz(std::max(1, int(gray.cols * s)), std::max(1, int(gray.rows * s)));
    cv::resize(gray, g, sz, 0, 0, cv::INTER_AREA);
    cv::resize(v, v, sz, 0, 0, cv::INTER_AREA);
    v = v == 255;
  }
  cv::Mat gx, gy, energy;
  cv::Sobel(g, gx, CV_32F, 1, 0);
  cv::Sobel(g, gy, CV_32F, 0, 1);
  energy = cv::abs(gx) + cv::abs(gy);
  energy.setTo(0, v == 0);
  cv::Mat ie, iv;
  cv::integral(energy, ie, CV_64F);
  cv::integral(v / 255, iv, CV_64F);
  const int w = std::max(1, int(std::lround(size_px * s)));
  const int stride = std::max(1, w / 4);
  double best = -1;
  cv::Rect best_rect(0, 0, w, w);
  for (int y = 0; y + w <= g.rows; y += stride)
    for (int x = 0; x + w <= g.cols; x += stride) {
      auto sum = [&](const cv::Mat& I) {
        return I.at<double>(y + w, x + w) - I.at<double>(y, x + w) - I.at<double>(y + w, x) +
               I.at<double>(y, x);
      };
      if (sum(iv) < 0.95 * w * w) continue;
      const double e = sum(ie);
      if (e > best) {
        best = e;
        best_rect = {x, y, w, w};
      }
    }
  cv::Rect out(int(best_rect.x / s), int(best_rect.y / s), size_px, size_px);
  out.x = std::min(out.x, gray.cols - size_px);
  out.y = std::min(out.y, gray.rows - size_px);
  return out;
}

}  // namespace evortho
