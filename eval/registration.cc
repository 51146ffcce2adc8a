#include "eval/registration.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <numeric>
#include <sstream>

#include <Eigen/Dense>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/seed.h"
#include "eval/metrics.h"

namespace evortho {
namespace {

constexpr float kOutside = -1e6f;  // map value for "no mosaic pixel"

cv::Mat To8Bit(const cv::Mat& m, const std::string& path,
               const ValueRange16& range16 = ValueRange16()) {
  cv::Mat out;
  switch (m.depth()) {
    case CV_8U:
      return m;
    case CV_16U: {
      const double span = std::max(range16.hi - range16.lo, 1e-9);
      m.convertTo(out, CV_8U, 255.0 / span, -range16.lo * 255.0 / span);  // saturates
      return out;
    }
    case CV_16S:
    case CV_32S:
    case CV_32F:
    case CV_64F:
      m.convertTo(out, CV_8U);
      return out;  // saturating
    default:
      throw Error("unsupported pixel type for evaluation", path);
  }
}

// 3x3 matrix of the affine map full-resolution px -> scaled px (OpenCV
// centre convention): scaled = (full + 0.5) * s - 0.5.
Eigen::Matrix3d ScaleMatrix(double s) {
  Eigen::Matrix3d m = Eigen::Matrix3d::Identity();
  m(0, 0) = m(1, 1) = s;
  m(0, 2) = m(1, 2) = 0.5 * s - 0.5;
  return m;
}

// Hartley normalisation: centroid to the origin, mean distance sqrt(2).
// Returns false when all points coincide.
bool NormalisingTransform(const std::vector<Eigen::Vector2d>& p, Eigen::Matrix3d* t) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& q : p) c += q;
  c /= double(p.size());
  double d = 0;
  for (const auto& q : p) d += (q - c).norm();
  d /= double(p.size());
  if (!(d > 1e-12)) return false;
  const double s = std::sqrt(2.0) / d;
  *t << s, 0, -s * c.x(), 0, s, -s * c.y(), 0, 0, 1;
  return true;
}

// Ratio of the smaller to the larger principal spread (0 = collinear).
double Spread(const std::vector<Eigen::Vector2d>& p) {
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& q : p) c += q;
  c /= double(p.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& q : p) cov += (q - c) * (q - c).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const double hi = es.eigenvalues()(1), lo = es.eigenvalues()(0);
  return hi > 0 ? std::sqrt(std::max(0.0, lo) / hi) : 0.0;
}

// Plain normalised DLT (no residual analysis). Returns false if degenerate;
// `why` says what.
bool Dlt(const std::vector<Eigen::Vector2d>& m, const std::vector<Eigen::Vector2d>& r,
         Eigen::Matrix3d* h, double* conditioning, std::string* why) {
  const int n = int(m.size());
  if (n < 4) {
    *why = "fewer than 4 points";
    return false;
  }
  constexpr double kMinSpread = 1e-3;
  if (Spread(m) < kMinSpread || Spread(r) < kMinSpread) {
    *why = "the points are (nearly) collinear";
    return false;
  }
  Eigen::Matrix3d tm, tr;
  if (!NormalisingTransform(m, &tm) || !NormalisingTransform(r, &tr)) {
    *why = "all points coincide";
    return false;
  }
  Eigen::MatrixXd a(2 * n, 9);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d x = tm * m[i].homogeneous();
    const Eigen::Vector3d u = tr * r[i].homogeneous();
    // Rows of x' cross (H x) = 0 with w' = 1 (Hartley & Zisserman eq. 4.3).
    a.row(2 * i) << 0, 0, 0, -x.x(), -x.y(), -1, u.y() * x.x(), u.y() * x.y(), u.y();
    a.row(2 * i + 1) << x.x(), x.y(), 1, 0, 0, 0, -u.x() * x.x(), -u.x() * x.y(), -u.x();
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeFullV);
  const Eigen::VectorXd& s = svd.singularValues();
  // With 4 points there are only 8 singular values; the 9th is 0.
  const double s8 = s.size() >= 9 ? s(8) : 0.0;
  const double s7 = s(7);
  if (!(s7 > 1e-9 * s(0))) {
    *why = "degenerate configuration (three or more points collinear)";
    return false;
  }
  if (conditioning) *conditioning = s8 / s7;
  const Eigen::VectorXd v = svd.matrixV().col(8);
  Eigen::Matrix3d hn;
  hn << v(0), v(1), v(2), v(3), v(4), v(5), v(6), v(7), v(8);
  // Three collinear points of a minimal set give a rank-2 (singular) solution.
  if (std::abs(hn.determinant()) < 1e-8 * std::pow(hn.norm(), 3)) {
    *why = "degenerate configuration (three or more points collinear)";
    return false;
  }
  Eigen::Matrix3d out = tr.inverse() * hn * tm;
  if (std::abs(out(2, 2)) > 1e-300) out /= out(2, 2);
  if (!out.allFinite() || std::abs(out.determinant()) < 1e-300) {
    *why = "the fitted homography is singular";
    return false;
  }
  *h = out;
  return true;
}

double Rms(const Eigen::Matrix3d& h, const std::vector<Eigen::Vector2d>& m,
           const std::vector<Eigen::Vector2d>& r) {
  double s = 0;
  for (size_t i = 0; i < m.size(); ++i) s += (ApplyHomography(h, m[i]) - r[i]).squaredNorm();
  return std::sqrt(s / double(m.size()));
}

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : line) {
    if (c == ',' || c == ';' || c == ' ' || c == '\t' || c == '\r') {
      if (!cur.empty()) out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  if (!cur.empty()) out.push_back(cur);
  return out;
}

bool ParseDouble(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end && *end == '\0' && end != s.c_str();
}

// SIFT features of a gray image inside a mask, at scale `s` of the input.
struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  double scale = 1.0;
};

Features Detect(const EvalRaster& raster, double s, int max_features) {
  Features f;
  f.scale = s;
  cv::Mat gray = GrayOf(raster.image), valid = raster.valid;
  if (s < 1.0) {
    const cv::Size size(std::max(1, int(std::lround(gray.cols * s))),
                        std::max(1, int(std::lround(gray.rows * s))));
    cv::resize(gray, gray, size, 0, 0, cv::INTER_AREA);
    cv::resize(valid, valid, size, 0, 0, cv::INTER_AREA);
    valid = valid == 255;
    f.scale = double(size.width) / raster.image.cols;
  }
  // Keep away from the mosaic edge: the alpha border is a strong false edge.
  cv::erode(valid, valid, cv::getStructuringElement(cv::MORPH_RECT, {9, 9}), {-1, -1}, 1,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create(max_features);
  sift->detectAndCompute(gray, valid, f.keypoints, f.descriptors);
  return f;
}

struct MatchResult {
  std::vector<cv::Point2f> mosaic, reference;  // full-resolution px
};

// Ratio-test matches mosaic -> reference, in full-resolution coordinates.
MatchResult MatchFeatures(const Features& m, const Features& r, double ratio) {
  MatchResult out;
  if (m.descriptors.empty() || r.descriptors.rows < 2) return out;
  // Approximate nearest neighbours (kd-trees): brute force is quadratic.
  // The trees are random: seeded from the data (core/seed.h).
  cv::FlannBasedMatcher matcher;
  std::vector<std::vector<cv::DMatch>> knn;
  {
    const ScopedCvRngSeed seed(SeedFromMat(r.descriptors, SeedFromMat(m.descriptors)));
    matcher.knnMatch(m.descriptors, r.descriptors, knn, 2);
  }
  for (const auto& k : knn) {
    if (k.size() < 2 || k[0].distance >= ratio * k[1].distance) continue;
    const cv::Point2f pm = m.keypoints[k[0].queryIdx].pt;
    const cv::Point2f pr = r.keypoints[k[0].trainIdx].pt;
    // Back to full resolution (inverse of ScaleMatrix).
    out.mosaic.emplace_back((pm.x + 0.5) / m.scale - 0.5, (pm.y + 0.5) / m.scale - 0.5);
    out.reference.emplace_back((pr.x + 0.5) / r.scale - 0.5, (pr.y + 0.5) / r.scale - 0.5);
  }
  return out;
}

Eigen::Matrix3d ToEigen(const cv::Mat& h) {
  Eigen::Matrix3d e;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) e(i, j) = h.at<double>(i, j);
  return e;
}

// The homography maps the mosaic sensibly: no mirror, no vanishing line
// through the mosaic, a scale within 1/50..50.
bool PlausibleHomography(const Eigen::Matrix3d& h, cv::Size mosaic, std::string* why) {
  const double w = mosaic.width, ht = mosaic.height;
  const std::vector<Eigen::Vector2d> corners = {{0, 0}, {w - 1, 0}, {w - 1, ht - 1}, {0, ht - 1}};
  for (const auto& c : corners) {
    const Eigen::Vector3d p = h * c.homogeneous();
    if (!(p.z() > 0)) {
      *why = "the homography puts the mosaic behind a vanishing line";
      return false;
    }
  }
  const double det = h.topLeftCorner<2, 2>().determinant() / (h(2, 2) * h(2, 2));
  if (!(det > 0)) {
    *why = "the homography mirrors the mosaic";
    return false;
  }
  if (det > 2500 || det < 1.0 / 2500) {
    *why = Str() << "implausible scale change (area ratio " << det << ")";
    return false;
  }
  return true;
}

void MapsFromHomography(const Eigen::Matrix3d& reference_from_mosaic, cv::Size ref_size,
                        cv::Mat* mx, cv::Mat* my) {
  const Eigen::Matrix3d m_from_r = reference_from_mosaic.inverse();
  mx->create(ref_size, CV_32F);
  my->create(ref_size, CV_32F);
  for (int y = 0; y < ref_size.height; ++y) {
    float* px = mx->ptr<float>(y);
    float* py = my->ptr<float>(y);
    for (int x = 0; x < ref_size.width; ++x) {
      const Eigen::Vector3d p = m_from_r * Eigen::Vector3d(x, y, 1);
      if (p.z() > 0) {
        px[x] = float(p.x() / p.z());
        py[x] = float(p.y() / p.z());
      } else {
        px[x] = py[x] = kOutside;
      }
    }
  }
}

Eigen::Vector2d GeoFromGt(const GeoTransform& gt, double col, double row) {
  return {gt[0] + col * gt[1] + row * gt[2], gt[3] + col * gt[4] + row * gt[5]};
}

bool PixelFromGt(const GeoTransform& gt, const Eigen::Vector2d& g, Eigen::Vector2d* px) {
  const double det = gt[1] * gt[5] - gt[2] * gt[4];
  if (!(std::abs(det) > 0)) return false;
  const double dx = g.x() - gt[0], dy = g.y() - gt[3];
  *px = {(gt[5] * dx - gt[2] * dy) / det, (-gt[4] * dx + gt[1] * dy) / det};
  return true;
}

// Mosaic GDAL pixel coordinates of reference GDAL pixel coordinates `ref_px`
// (corner convention), through both georeferencings; NaN when the CRS
// transformation fails.
std::vector<Eigen::Vector2d> MosaicPixelsOfReferencePixels(
    const GeoTransform& ref_gt, const std::string& ref_crs, const GeoTransform& mos_gt,
    const std::string& mos_crs, const std::vector<Eigen::Vector2d>& ref_px) {
  std::vector<Eigen::Vector3d> g(ref_px.size());
  for (size_t i = 0; i < ref_px.size(); ++i)
    g[i] << GeoFromGt(ref_gt, ref_px[i].x(), ref_px[i].y()), 0.0;
  if (ref_crs != mos_crs) g = TransformPoints(ref_crs, mos_crs, g);
  std::vector<Eigen::Vector2d> out(ref_px.size());
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (size_t i = 0; i < g.size(); ++i) {
    Eigen::Vector2d p(nan, nan);
    if (g[i].allFinite()) PixelFromGt(mos_gt, g[i].head<2>(), &p);
    out[i] = p;
  }
  return out;
}

}  // namespace

namespace {

// The colour bands (1 or 3, BGR) and validity of a window of a raster.
struct ColourAndValid {
  cv::Mat colour, valid;
};

ColourAndValid ReadColourAndValid(const GeoRaster& raster, const cv::Rect& window) {
  const RasterInfo& info = raster.info();
  cv::Mat data = raster.Read(window, /*bgr_order=*/true);
  const int bands = data.channels();
  const bool alpha = info.has_alpha && (bands == 2 || bands == 4);
  const int colour_bands = alpha ? bands - 1 : bands;
  std::vector<cv::Mat> ch;
  cv::split(data, ch);
  ColourAndValid out;
  out.valid = cv::Mat(data.size(), CV_8UC1, cv::Scalar(255));
  if (alpha) {
    out.valid = ch[bands - 1] > 0;
  } else {
    // GDAL semantics for RGB with nodata: a pixel is nodata when every
    // colour band equals its nodata value.
    bool any_nodata = false;
    cv::Mat all_nodata(data.size(), CV_8UC1, cv::Scalar(255));
    for (int b = 0; b < std::min(colour_bands, 3); ++b) {
      const int file_band = (colour_bands >= 3 && b < 3) ? 3 - b : b + 1;
      const auto& nd = info.nodata.size() >= size_t(file_band) ? info.nodata[file_band - 1]
                                                               : std::optional<double>();
      if (!nd) {
        all_nodata.setTo(0);
        continue;
      }
      any_nodata = true;
      cv::Mat d;
      ch[b].convertTo(d, CV_64F);
      all_nodata &= (d == *nd);
    }
    if (any_nodata) out.valid = all_nodata == 0;
  }
  if (colour_bands >= 3) {
    std::vector<cv::Mat> bgr = {ch[0], ch[1], ch[2]};
    cv::merge(bgr, out.colour);
  } else {
    out.colour = ch[0];
  }
  return out;
}

}  // namespace

ValueRange16 ValidValueRange16(const std::string& path) {
  GeoRaster raster = GeoRaster::Open(path);
  const RasterInfo& info = raster.info();
  const ColourAndValid cv_ = ReadColourAndValid(raster, cv::Rect(0, 0, info.width, info.height));
  ValueRange16 r;
  if (cv::countNonZero(cv_.valid) == 0) return r;
  double lo = 65535, hi = 0;
  std::vector<cv::Mat> ch;
  cv::split(cv_.colour, ch);
  for (const cv::Mat& c : ch) {
    double a, b;
    cv::minMaxLoc(c, &a, &b, nullptr, nullptr, cv_.valid);
    lo = std::min(lo, a);
    hi = std::max(hi, b);
  }
  r.lo = lo;
  r.hi = std::max(hi, lo + 1);
  return r;
}

EvalRaster ReadEvalRaster(const std::string& path, cv::Rect window, int decimation,
                          const ValueRange16& range16) {
  EVORTHO_CHECK(decimation >= 1);
  GeoRaster raster = GeoRaster::Open(path);
  const RasterInfo& info = raster.info();
  const cv::Rect full(0, 0, info.width, info.height);
  window = window.area() > 0 ? (window & full) : full;
  if (window.area() <= 0) throw Error("requested window is outside the raster", path);
  ColourAndValid data = ReadColourAndValid(raster, window);
  EvalRaster out;
  out.path = path;
  out.valid = data.valid;
  cv::Mat img = To8Bit(data.colour, path, range16);
  if (data.colour.depth() == CV_16U) {
    out.bits_per_sample = 16;
    out.value_lo = range16.lo;
    out.value_hi = range16.hi;
  }
  img.setTo(0, out.valid == 0);

  out.georeferenced = info.has_geotransform && !info.crs_wkt.empty();
  out.crs_wkt = info.crs_wkt;
  const auto& gt = info.geotransform;
  const Eigen::Vector2d origin = info.GeoFromPixel(window.x, window.y);
  out.geotransform = {origin.x(), gt[1] * decimation, gt[2] * decimation,
                      origin.y(), gt[4] * decimation, gt[5] * decimation};
  out.decimation = decimation;
  if (decimation > 1) {
    const cv::Size size(img.cols / decimation, img.rows / decimation);
    if (size.area() <= 0) throw Error("window too small for the decimation", path);
    const cv::Rect crop(0, 0, size.width * decimation, size.height * decimation);
    cv::Mat small, small_valid;
    cv::resize(img(crop), small, size, 0, 0, cv::INTER_AREA);
    cv::resize(out.valid(crop), small_valid, size, 0, 0, cv::INTER_AREA);
    img = small;
    out.valid = small_valid == 255;
  }
  out.image = img;
  return out;
}

EvalRaster MakeEvalRaster(const cv::Mat& image8, const cv::Mat& valid) {
  EVORTHO_CHECK(image8.depth() == CV_8U);
  EVORTHO_CHECK(image8.channels() == 1 || image8.channels() == 3);
  EvalRaster r;
  r.image = image8;
  r.valid = valid.empty() ? cv::Mat(image8.size(), CV_8UC1, cv::Scalar(255)) : (valid != 0);
  return r;
}

std::string RegistrationMethodName(RegistrationMethod method) {
  switch (method) {
    case RegistrationMethod::kGeo:
      return "geo";
    case RegistrationMethod::kPoints:
      return "points";
    case RegistrationMethod::kAuto:
      return "auto";
    case RegistrationMethod::kSameGrid:
      return "same-grid";
  }
  return "?";
}

Eigen::Vector2d ApplyHomography(const Eigen::Matrix3d& h, const Eigen::Vector2d& p) {
  const Eigen::Vector3d q = h * p.homogeneous();
  return q.head<2>() / q.z();
}

HomographyFit FitHomographyDlt(const std::vector<PointPair>& pairs, const std::string& source) {
  // Usable pairs: finite and not a repeat of an earlier pair.
  std::vector<int> used;
  for (int i = 0; i < int(pairs.size()); ++i) {
    const auto& p = pairs[i];
    if (!p.mosaic_px.allFinite() || !p.reference_px.allFinite()) continue;
    bool dup = false;
    for (int j : used)
      dup = dup || ((pairs[j].mosaic_px - p.mosaic_px).norm() < 1e-9 ||
                    (pairs[j].reference_px - p.reference_px).norm() < 1e-9);
    if (!dup) used.push_back(i);
  }
  if (used.size() < 4)
    throw Error(Str() << "only " << used.size()
                      << " usable point pairs (finite, distinct); a homography "
                         "needs at least 4 (5 or more recommended)",
                source, "points");
  std::vector<Eigen::Vector2d> m, r;
  for (int i : used) {
    m.push_back(pairs[i].mosaic_px);
    r.push_back(pairs[i].reference_px);
  }
  HomographyFit fit;
  std::string why;
  if (!Dlt(m, r, &fit.reference_from_mosaic, &fit.conditioning, &why))
    throw Error("cannot fit a homography: " + why, source, "points");
  fit.rms_px = Rms(fit.reference_from_mosaic, m, r);

  const int n = int(used.size());
  fit.residuals.resize(n);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto fit_without = [&](const std::vector<int>& keep, Eigen::Matrix3d* h) {
    std::vector<Eigen::Vector2d> mm, rr;
    for (int k : keep) {
      mm.push_back(m[k]);
      rr.push_back(r[k]);
    }
    std::string w;
    return Dlt(mm, rr, h, nullptr, &w);
  };
  for (int i = 0; i < n; ++i) {
    PointResidual& res = fit.residuals[i];
    res.index = used[i];
    res.line = pairs[used[i]].line;
    res.residual_px = (ApplyHomography(fit.reference_from_mosaic, m[i]) - r[i]).norm();
    res.leave_one_out_px = nan;
    if (n >= 5) {
      std::vector<int> keep;
      for (int k = 0; k < n; ++k)
        if (k != i) keep.push_back(k);
      Eigen::Matrix3d h;
      if (fit_without(keep, &h)) res.leave_one_out_px = (ApplyHomography(h, m[i]) - r[i]).norm();
    }
  }
  // Outlier naming: repeatedly take the point whose removal leaves the most
  // consistent fit; flag it when it lies far from where the rest put it.
  // Needs >= 5 points left after removal to judge consistency.
  constexpr double kMinFlagPx = 3.0;
  std::vector<int> active(n);
  std::iota(active.begin(), active.end(), 0);
  while (int(active.size()) >= 6) {
    int best = -1;
    double best_rms = std::numeric_limits<double>::infinity();
    double best_loo = 0;
    for (int i : active) {
      std::vector<int> keep;
      for (int k : active)
        if (k != i) keep.push_back(k);
      Eigen::Matrix3d h;
      if (!fit_without(keep, &h)) continue;
      std::vector<Eigen::Vector2d> mm, rr;
      for (int k : keep) {
        mm.push_back(m[k]);
        rr.push_back(r[k]);
      }
      const double rms = Rms(h, mm, rr);
      if (rms < best_rms) {
        best_rms = rms;
        best = i;
        best_loo = (ApplyHomography(h, m[i]) - r[i]).norm();
      }
    }
    if (best < 0 || !(best_loo > std::max(kMinFlagPx, 4.0 * best_rms))) break;
    fit.residuals[best].suspect = true;
    active.erase(std::find(active.begin(), active.end(), best));
  }
  return fit;
}

std::vector<PointPair> ReadPointPairs(const std::string& path, bool map_units,
                                      const RasterInfo* mosaic_info,
                                      const RasterInfo* reference_info) {
  std::ifstream in(path);
  if (!in) throw Error("cannot open points file", path);
  if (map_units && (!mosaic_info || !reference_info || !mosaic_info->has_geotransform ||
                    !reference_info->has_geotransform))
    throw Error(
        "points in map units need both the mosaic and the reference to be "
        "georeferenced",
        path);
  std::vector<PointPair> pairs;
  std::string line;
  int line_no = 0;
  bool seen_data = false;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const auto f = SplitFields(line);
    double v[4];
    bool numeric = f.size() == 4;
    for (int k = 0; numeric && k < 4; ++k) numeric = ParseDouble(f[k], &v[k]);
    if (!numeric) {
      if (!seen_data && !pairs.size() && f.size() == 4 && !ParseDouble(f[0], &v[0])) {
        seen_data = true;  // header line
        continue;
      }
      throw Error(Str() << "expected 4 numbers mosaic_x,mosaic_y,ref_x,ref_y, got '" << line << "'",
                  path, Str() << "line " << line_no);
    }
    seen_data = true;
    for (int k = 0; k < 4; ++k)
      if (!std::isfinite(v[k]))
        throw Error("non-finite coordinate", path, Str() << "line " << line_no);
    PointPair p;
    p.line = line_no;
    if (map_units) {
      // Map -> GDAL pixel (corner convention) -> OpenCV centre convention.
      p.mosaic_px = mosaic_info->PixelFromGeo(v[0], v[1]) - Eigen::Vector2d(0.5, 0.5);
      p.reference_px = reference_info->PixelFromGeo(v[2], v[3]) - Eigen::Vector2d(0.5, 0.5);
    } else {
      p.mosaic_px = {v[0], v[1]};
      p.reference_px = {v[2], v[3]};
    }
    pairs.push_back(p);
  }
  if (pairs.empty()) throw Error("no point pairs in file", path);
  return pairs;
}

bool AutoRegistrationOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "auto registration: " + m;
    return false;
  };
  if (coarse_max_px < 64) return fail("coarse_max_px must be >= 64");
  if (!(ratio > 0 && ratio < 1)) return fail("ratio must be in (0, 1)");
  if (!(coarse_ransac_px > 0) || !(refine_ransac_px > 0) || !(guide_px > 0))
    return fail("thresholds must be > 0");
  if (min_inliers < 4) return fail("min_inliers must be >= 4");
  if (refine_max_px < coarse_max_px) return fail("refine_max_px must be >= coarse_max_px");
  if (max_features < 10) return fail("max_features must be >= 10");
  return true;
}

bool RegistrationOptions::Check(std::string* error) const {
  if (method == RegistrationMethod::kPoints && points_path.empty()) {
    if (error) *error = "points registration needs a points file";
    return false;
  }
  if (geo_grid_px < 1) {
    if (error) *error = "geo_grid_px must be >= 1";
    return false;
  }
  return auto_options.Check(error);
}

bool GeoWindowOfMosaic(const RasterInfo& mosaic, const RasterInfo& reference, cv::Rect* window,
                       int* decimation) {
  // Sample the reference outline and centre; bound their mosaic pixels.
  std::vector<Eigen::Vector2d> ref_px;
  constexpr int kSteps = 16;
  for (int i = 0; i <= kSteps; ++i) {
    const double t = double(i) / kSteps;
    ref_px.push_back({t * reference.width, 0});
    ref_px.push_back({t * reference.width, double(reference.height)});
    ref_px.push_back({0, t * reference.height});
    ref_px.push_back({double(reference.width), t * reference.height});
  }
  const Eigen::Vector2d c(reference.width / 2.0, reference.height / 2.0);
  ref_px.push_back(c);
  ref_px.push_back(c + Eigen::Vector2d(1, 0));
  ref_px.push_back(c + Eigen::Vector2d(0, 1));
  const auto mp = MosaicPixelsOfReferencePixels(reference.geotransform, reference.crs_wkt,
                                                mosaic.geotransform, mosaic.crs_wkt, ref_px);
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : mp) {
    if (!p.allFinite()) continue;
    x0 = std::min(x0, p.x());
    y0 = std::min(y0, p.y());
    x1 = std::max(x1, p.x());
    y1 = std::max(y1, p.y());
  }
  const size_t nc = mp.size();
  const Eigen::Vector2d pc = mp[nc - 3], px = mp[nc - 2], py = mp[nc - 1];
  int dec = 1;
  if (pc.allFinite() && px.allFinite() && py.allFinite()) {
    // One reference pixel in mosaic pixels (geometric mean of both axes).
    const double step = std::sqrt((px - pc).norm() * (py - pc).norm());
    if (step + 1e-6 >= 2.0) dec = int(std::floor(step + 1e-6));
  }
  if (!(x1 >= x0)) return false;
  const cv::Rect full(0, 0, mosaic.width, mosaic.height);
  const int margin = 2 * dec + 2;
  cv::Rect w(int(std::floor(x0)) - margin, int(std::floor(y0)) - margin, 0, 0);
  w.width = int(std::ceil(x1)) + margin - w.x;
  w.height = int(std::ceil(y1)) + margin - w.y;
  // Align the window to the decimation blocks of the full raster.
  w.x -= ((w.x % dec) + dec) % dec;
  w.y -= ((w.y % dec) + dec) % dec;
  w &= full;
  if (w.area() <= 0) return false;
  // Keep at least a few output pixels after decimation.
  while (dec > 1 && (w.width / dec < 4 || w.height / dec < 4)) --dec;
  *window = w;
  *decimation = dec;
  return true;
}

namespace {

// The registration methods: each fills `reg` (maps, homography, figures)
// and returns false with the reason when it cannot register (points: bad
// point files throw).

bool RegisterSameGrid(const EvalRaster& mosaic, const cv::Size& ref_size, Registration* out,
                      std::string* failure) {
  Registration& reg = *out;
  auto fail = [&](const std::string& reason) {
    *failure = reason;
    return false;
  };
  if (mosaic.image.size() != ref_size)
    return fail(Str() << "same-grid registration needs equal sizes, mosaic " << mosaic.image.cols
                      << "x" << mosaic.image.rows << " vs reference " << ref_size.width << "x"
                      << ref_size.height);
  reg.has_homography = true;
  MapsFromHomography(Eigen::Matrix3d::Identity(), ref_size, &reg.mosaic_x, &reg.mosaic_y);
  return true;
}

void RegisterByPoints(const RegistrationOptions& options, const EvalRaster& mosaic,
                      const EvalRaster& reference, const RasterInfo* mosaic_info,
                      const RasterInfo* reference_info, Registration* out) {
  Registration& reg = *out;
  const cv::Size ref_size = reference.image.size();
  auto pairs =
      ReadPointPairs(options.points_path, options.points_map_units, mosaic_info, reference_info);
  // Points are in full-resolution pixels; the images may be decimated.
  for (auto& p : pairs) {
    p.mosaic_px = (p.mosaic_px.array() + 0.5) / mosaic.decimation - 0.5;
    p.reference_px = (p.reference_px.array() + 0.5) / reference.decimation - 0.5;
  }
  const HomographyFit fit = FitHomographyDlt(pairs, options.points_path);
  reg.reference_from_mosaic = ScaleMatrix(reference.decimation) * fit.reference_from_mosaic *
                              ScaleMatrix(1.0 / mosaic.decimation);
  reg.has_homography = true;
  reg.residuals = fit.residuals;
  reg.rms_px = fit.rms_px * reference.decimation;
  for (auto& r : reg.residuals) {
    r.residual_px *= reference.decimation;
    r.leave_one_out_px *= reference.decimation;
  }
  if (pairs.size() == 5)
    reg.notes.push_back(
        "5 points leave only 2 redundant equations: a wrong point cannot "
        "be told apart from the others; add more points to check them");
  for (const auto& r : reg.residuals)
    if (r.suspect)
      reg.notes.push_back(Str() << "point " << r.index + 1 << " (line " << r.line
                                << ") looks wrong: " << r.leave_one_out_px
                                << " px from where the other points put it");
  MapsFromHomography(fit.reference_from_mosaic, ref_size, &reg.mosaic_x, &reg.mosaic_y);
}

// SIFT matches and RANSAC on coarse copies, refined by matches guided by
// the coarse homography at higher resolution.
bool RegisterAuto(const RegistrationOptions& options, const EvalRaster& mosaic,
                  const EvalRaster& reference, Registration* out, std::string* failure) {
  Registration& reg = *out;
  const cv::Size ref_size = reference.image.size();
  std::string why;
  auto fail = [&](const std::string& reason) {
    *failure = reason;
    return false;
  };
  const auto& ao = options.auto_options;
  auto scale_for = [](cv::Size s, int max_px) {
    return std::min(1.0, double(max_px) / std::max(s.width, s.height));
  };
  const double sm = scale_for(mosaic.image.size(), ao.coarse_max_px);
  const double sr = scale_for(ref_size, ao.coarse_max_px);
  Timer timer;
  const Features fm = Detect(mosaic, sm, ao.max_features);
  const Features fr = Detect(reference, sr, ao.max_features);
  MatchResult mr = MatchFeatures(fm, fr, ao.ratio);
  LogInfo("eval", Str() << "auto registration: " << fm.keypoints.size() << " / "
                        << fr.keypoints.size() << " SIFT features, " << mr.mosaic.size()
                        << " ratio-test matches");
  if (int(mr.mosaic.size()) < ao.min_inliers)
    return fail(Str() << "only " << mr.mosaic.size() << " feature matches (need " << ao.min_inliers
                      << ")");
  std::vector<uchar> inl;
  cv::Mat h = cv::findHomography(mr.mosaic, mr.reference, cv::RANSAC,
                                 ao.coarse_ransac_px / fr.scale, inl, 5000, 0.999);
  const int coarse_inliers = cv::countNonZero(inl);
  if (h.empty() || coarse_inliers < ao.min_inliers)
    return fail(Str() << "only " << coarse_inliers << " RANSAC inliers among " << mr.mosaic.size()
                      << " matches (need " << ao.min_inliers << ")");
  Eigen::Matrix3d hc = ToEigen(h);
  reg.matches = int(mr.mosaic.size());
  reg.inliers = coarse_inliers;
  std::vector<cv::Point2f> in_m, in_r;
  for (size_t i = 0; i < inl.size(); ++i)
    if (inl[i]) {
      in_m.push_back(mr.mosaic[i]);
      in_r.push_back(mr.reference[i]);
    }
  if (ao.refine && (sm < 1.0 || sr < 1.0)) {
    const double fm_s = scale_for(mosaic.image.size(), ao.refine_max_px);
    const double fr_s = scale_for(ref_size, ao.refine_max_px);
    const Features gm = Detect(mosaic, fm_s, ao.max_features);
    const Features gr = Detect(reference, fr_s, ao.max_features);
    MatchResult all = MatchFeatures(gm, gr, ao.ratio);
    MatchResult guided;
    for (size_t i = 0; i < all.mosaic.size(); ++i) {
      const Eigen::Vector2d pr =
          ApplyHomography(hc, Eigen::Vector2d(all.mosaic[i].x, all.mosaic[i].y));
      if ((pr - Eigen::Vector2d(all.reference[i].x, all.reference[i].y)).norm() < ao.guide_px) {
        guided.mosaic.push_back(all.mosaic[i]);
        guided.reference.push_back(all.reference[i]);
      }
    }
    std::vector<uchar> inl2;
    cv::Mat h2;
    if (int(guided.mosaic.size()) >= ao.min_inliers)
      h2 = cv::findHomography(guided.mosaic, guided.reference, cv::RANSAC,
                              ao.refine_ransac_px / gr.scale, inl2, 5000, 0.999);
    const int n2 = h2.empty() ? 0 : cv::countNonZero(inl2);
    if (n2 >= ao.min_inliers) {
      hc = ToEigen(h2);
      reg.matches = int(guided.mosaic.size());
      reg.inliers = n2;
      in_m.clear();
      in_r.clear();
      for (size_t i = 0; i < inl2.size(); ++i)
        if (inl2[i]) {
          in_m.push_back(guided.mosaic[i]);
          in_r.push_back(guided.reference[i]);
        }
    } else {
      reg.notes.push_back(Str() << "full-resolution refinement found only " << n2
                                << " inliers; coarse homography kept");
    }
  }
  double s2 = 0;
  for (size_t i = 0; i < in_m.size(); ++i)
    s2 += (ApplyHomography(hc, Eigen::Vector2d(in_m[i].x, in_m[i].y)) -
           Eigen::Vector2d(in_r[i].x, in_r[i].y))
              .squaredNorm();
  reg.rms_px = in_m.empty() ? 0 : std::sqrt(s2 / in_m.size());
  if (!PlausibleHomography(hc, mosaic.image.size(), &why)) return fail(why);
  reg.reference_from_mosaic = hc;
  reg.has_homography = true;
  LogInfo("eval", Str() << "auto registration: " << reg.inliers << " inliers, RMS " << reg.rms_px
                        << " px, " << timer.ElapsedSeconds() << " s");
  MapsFromHomography(hc, ref_size, &reg.mosaic_x, &reg.mosaic_y);
  return true;
}

// Reference pixels -> mosaic pixels through both georeferences, exact on a
// grid of geo_grid_px and bilinear in between.
bool RegisterByGeo(const RegistrationOptions& options, const EvalRaster& mosaic,
                   const EvalRaster& reference, Registration* out, std::string* failure) {
  Registration& reg = *out;
  const cv::Size ref_size = reference.image.size();
  auto fail = [&](const std::string& reason) {
    *failure = reason;
    return false;
  };
  if (!mosaic.georeferenced || !reference.georeferenced)
    throw Error("--geo needs both rasters georeferenced (geotransform and CRS)",
                !mosaic.georeferenced ? mosaic.path : reference.path);
  const int step = options.geo_grid_px;
  const int gw = (ref_size.width - 1 + step - 1) / step + 1;
  const int gh = (ref_size.height - 1 + step - 1) / step + 1;
  std::vector<Eigen::Vector2d> grid;
  grid.reserve(size_t(gw) * gh);
  for (int j = 0; j < gh; ++j)
    for (int i = 0; i < gw; ++i)
      grid.push_back({std::min(i * step, ref_size.width - 1) + 0.5,
                      std::min(j * step, ref_size.height - 1) + 0.5});
  const auto mp = MosaicPixelsOfReferencePixels(reference.geotransform, reference.crs_wkt,
                                                mosaic.geotransform, mosaic.crs_wkt, grid);
  reg.mosaic_x.create(ref_size, CV_32F);
  reg.mosaic_y.create(ref_size, CV_32F);
  int inside = 0;
  for (int y = 0; y < ref_size.height; ++y) {
    const int j0 = std::min(y / step, gh - 1), j1 = std::min(j0 + 1, gh - 1);
    const double y0 = std::min(j0 * step, ref_size.height - 1);
    const double y1 = std::min(j1 * step, ref_size.height - 1);
    const double ty = y1 > y0 ? (y - y0) / (y1 - y0) : 0.0;
    float* px = reg.mosaic_x.ptr<float>(y);
    float* py = reg.mosaic_y.ptr<float>(y);
    for (int x = 0; x < ref_size.width; ++x) {
      const int i0 = std::min(x / step, gw - 1), i1 = std::min(i0 + 1, gw - 1);
      const double x0 = std::min(i0 * step, ref_size.width - 1);
      const double x1 = std::min(i1 * step, ref_size.width - 1);
      const double tx = x1 > x0 ? (x - x0) / (x1 - x0) : 0.0;
      const Eigen::Vector2d p = (1 - ty) * ((1 - tx) * mp[j0 * gw + i0] + tx * mp[j0 * gw + i1]) +
                                ty * ((1 - tx) * mp[j1 * gw + i0] + tx * mp[j1 * gw + i1]);
      if (!p.allFinite()) {
        px[x] = py[x] = kOutside;
        continue;
      }
      // GDAL corner convention -> OpenCV centre convention.
      px[x] = float(p.x() - 0.5);
      py[x] = float(p.y() - 0.5);
      inside += (px[x] >= 0 && py[x] >= 0 && px[x] <= mosaic.image.cols - 1 &&
                 py[x] <= mosaic.image.rows - 1);
    }
  }
  if (inside == 0) return fail("the mosaic and the reference do not overlap");
  return true;
}

}  // namespace

Registration Register(const RegistrationOptions& options, const EvalRaster& mosaic,
                      const EvalRaster& reference, const RasterInfo* mosaic_info,
                      const RasterInfo* reference_info) {
  std::string why;
  if (!options.Check(&why)) throw Error("bad registration options: " + why);
  Registration reg;
  reg.method = options.method;
  const cv::Size ref_size = reference.image.size();
  auto fail = [&](const std::string& reason) {
    reg.ok = false;
    reg.failure_reason = reason;
    LogWarning("eval", "registration failed: " + reason);
    return reg;
  };

  std::string failure;
  switch (options.method) {
    case RegistrationMethod::kSameGrid:
      if (!RegisterSameGrid(mosaic, ref_size, &reg, &failure)) return fail(failure);
      break;
    case RegistrationMethod::kPoints:
      RegisterByPoints(options, mosaic, reference, mosaic_info, reference_info, &reg);
      break;
    case RegistrationMethod::kAuto:
      if (!RegisterAuto(options, mosaic, reference, &reg, &failure)) return fail(failure);
      break;
    case RegistrationMethod::kGeo:
      if (!RegisterByGeo(options, mosaic, reference, &reg, &failure)) return fail(failure);
      break;
  }
  reg.ok = true;
  return reg;
}

void WarpToReference(const Registration& registration, const EvalRaster& mosaic, cv::Mat* image,
                     cv::Mat* valid) {
  EVORTHO_CHECK(registration.ok);
  cv::remap(mosaic.image, *image, registration.mosaic_x, registration.mosaic_y, cv::INTER_LINEAR,
            cv::BORDER_CONSTANT, cv::Scalar::all(0));
  cv::Mat v;
  cv::remap(mosaic.valid, v, registration.mosaic_x, registration.mosaic_y, cv::INTER_LINEAR,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  *valid = v == 255;
  image->setTo(cv::Scalar::all(0), *valid == 0);
}

}  // namespace evortho
