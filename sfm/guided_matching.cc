#include "sfm/guided_matching.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include <opencv2/core/hal/hal.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"

namespace evortho {
namespace {

// Where a keypoint's partner may lie: within `radius` of the segment p0-p1
// and, with a line, within `line_band` of it (a_x + b_y + c = 0, a^2 + b^2 = 1).
struct Region {
  bool valid = false;
  Eigen::Vector2d p0 = Eigen::Vector2d::Zero(), p1 = Eigen::Vector2d::Zero();
  double radius = 0;
  bool has_line = false;
  Eigen::Vector3d line = Eigen::Vector3d::Zero();
  double line_band = 0;

  bool Contains(const Eigen::Vector2d& x) const {
    const Eigen::Vector2d d = p1 - p0;
    const double len2 = d.squaredNorm();
    const double s = len2 > 0 ? std::clamp((x - p0).dot(d) / len2, 0.0, 1.0) : 0.0;
    if ((x - (p0 + s * d)).squaredNorm() > radius * radius) return false;
    return !has_line || std::abs(line.dot(x.homogeneous())) <= line_band;
  }
};
using RegionFn = std::function<Region(const Eigen::Vector2d&)>;

// Keypoints binned in square cells, for the candidates of a region.
class KeypointGrid {
 public:
  KeypointGrid(const ImageFeatures& f, const std::vector<int>& ids, double cell_px)
      : cell_(cell_px) {
    double w = f.width, h = f.height;
    for (int i : ids) {
      w = std::max<double>(w, f.keypoints[i].x() + 1);
      h = std::max<double>(h, f.keypoints[i].y() + 1);
    }
    nx_ = std::max(1, static_cast<int>(std::ceil(w / cell_)));
    ny_ = std::max(1, static_cast<int>(std::ceil(h / cell_)));
    cells_.resize(static_cast<size_t>(nx_) * ny_);
    for (int i : ids) {
      const int cx = std::clamp(static_cast<int>(f.keypoints[i].x() / cell_), 0, nx_ - 1);
      const int cy = std::clamp(static_cast<int>(f.keypoints[i].y() / cell_), 0, ny_ - 1);
      cells_[static_cast<size_t>(cy) * nx_ + cx].push_back(i);
    }
  }
  // Calls f(id) for every keypoint in cells meeting the region's box.
  template <class F>
  void ForEachNear(const Region& r, F&& f) const {
    const Eigen::Vector2d lo = r.p0.cwiseMin(r.p1).array() - r.radius;
    const Eigen::Vector2d hi = r.p0.cwiseMax(r.p1).array() + r.radius;
    const int x0 = std::max(0, static_cast<int>(std::floor(lo.x() / cell_)));
    const int y0 = std::max(0, static_cast<int>(std::floor(lo.y() / cell_)));
    const int x1 = std::min(nx_ - 1, static_cast<int>(std::floor(hi.x() / cell_)));
    const int y1 = std::min(ny_ - 1, static_cast<int>(std::floor(hi.y() / cell_)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x)
        for (int id : cells_[static_cast<size_t>(y) * nx_ + x]) f(id);
  }

 private:
  double cell_;
  int nx_ = 1, ny_ = 1;
  std::vector<std::vector<int>> cells_;
};

double DescriptorDistance(const cv::Mat& a, int i, const cv::Mat& b, int j) {
  if (a.type() == CV_8U) return cv::hal::normHamming(a.ptr<uchar>(i), b.ptr<uchar>(j), a.cols);
  return cv::hal::normL2Sqr_(a.ptr<float>(i), b.ptr<float>(j), a.cols);
}

// Best candidate of row q of `from` among the keypoints of `to` in the
// region, -1 unless it is nearer than max_descriptor_distance and passes the
// ratio test against the second nearest in the region widened to
// ratio_min_radius_px (keypoints within 2 px of the best left out). Distances of
// float descriptors are squared, so are the limits.
int BestInRegion(const GuidedMatchingOptions& o, const ImageFeatures& from, int q,
                 const ImageFeatures& to, const KeypointGrid& grid, const Region& region) {
  Region wide = region;
  wide.radius = std::max(region.radius, o.ratio_min_radius_px);
  wide.has_line = false;
  double d1 = std::numeric_limits<double>::infinity();
  int best = -1;
  thread_local std::vector<std::pair<double, int>> others;
  others.clear();
  grid.ForEachNear(wide, [&](int j) {
    const Eigen::Vector2d x = to.keypoints[j].cast<double>();
    if (!wide.Contains(x)) return;
    const double d = DescriptorDistance(from.descriptors, q, to.descriptors, j);
    others.emplace_back(d, j);
    if (d < d1 && region.Contains(x)) {
      d1 = d;
      best = j;
    }
  });
  if (best < 0) return -1;
  const bool binary = from.IsBinary();
  const double limit =
      binary ? o.max_descriptor_distance : o.max_descriptor_distance * o.max_descriptor_distance;
  if (o.max_descriptor_distance > 0 && d1 > limit) return -1;
  double d2 = std::numeric_limits<double>::infinity();
  const Eigen::Vector2f xb = to.keypoints[best];
  for (const auto& [d, j] : others)
    if (j != best && d < d2 && (to.keypoints[j] - xb).squaredNorm() > 4.0f) d2 = d;
  const double r = binary ? o.ratio : o.ratio * o.ratio;
  return std::isinf(d2) || d1 < r * d2 ? best : -1;
}

// Ratio test within regions a -> b, then the mutual check b -> a among the
// keypoints `ids_a` of image a.
std::vector<std::pair<int, int>> MatchInRegions(const GuidedMatchingOptions& o,
                                                const ImageFeatures& a, const ImageFeatures& b,
                                                const std::vector<int>& ids_a, const RegionFn& ab,
                                                const RegionFn& ba, double cell_px,
                                                MatchStageCounts* counts) {
  std::vector<std::pair<int, int>> out;
  MatchStageCounts c;
  c.num_a = static_cast<int>(ids_a.size());
  c.num_b = static_cast<int>(b.size());
  if (a.size() < 2 || b.size() < 2 || a.IsBinary() != b.IsBinary() ||
      a.descriptors.cols != b.descriptors.cols) {
    if (counts) *counts = c;
    return out;
  }
  std::vector<int> all_b(b.size());
  for (size_t j = 0; j < b.size(); ++j) all_b[j] = static_cast<int>(j);
  const KeypointGrid grid_b(b, all_b, cell_px);
  std::vector<std::pair<int, int>> forward;
  for (int i : ids_a) {
    const Region r = ab(a.keypoints[i].cast<double>());
    if (!r.valid) continue;
    const int j = BestInRegion(o, a, i, b, grid_b, r);
    if (j >= 0) forward.emplace_back(i, j);
  }
  c.ratio_ab = static_cast<int>(forward.size());
  if (!o.mutual_check) {
    c.mutual = c.ratio_ab;
    if (counts) *counts = c;
    return forward;
  }
  const KeypointGrid grid_a(a, ids_a, cell_px);
  std::vector<int> back(b.size(), -2);  // -2 = not asked yet
  for (const auto& [i, j] : forward) {
    if (back[j] == -2) {
      const Region r = ba(b.keypoints[j].cast<double>());
      back[j] = r.valid ? BestInRegion(o, b, j, a, grid_a, r) : -1;
      c.ratio_ba += back[j] >= 0;
    }
    if (back[j] == i) out.emplace_back(i, j);
  }
  c.mutual = static_cast<int>(out.size());
  if (counts) *counts = c;
  return out;
}

// The epipolar segment of pixel x of image a in image b between the two
// ground heights (a band of p.band_px around it).
Region PredictSegment(const PairPrediction& p, const Eigen::Vector2d& x) {
  Region r;
  const Eigen::Vector3d d = p.a_from_world.rotation.conjugate() * p.camera_a->CamFromImg(x);
  const Eigen::Vector3d c = CenterInWorld(p.a_from_world);
  if (d.z() > -1e-6) return r;  // looks at or above the horizon
  const double z_low = p.ground_low_m;
  if (z_low >= c.z() - 0.5) return r;
  // Relief above the camera is meaningless: the top stays below it.
  const double z_high = std::min(p.ground_high_m, c.z() - 0.05 * (c.z() - z_low));
  Eigen::Vector2d ends[2];
  const double zs[2] = {z_low, std::max(z_low, z_high)};
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector3d X = c + (zs[k] - c.z()) / d.z() * d;
    const Eigen::Vector3d pc = p.b_from_world * X;
    if (pc.z() <= 1e-6) return r;
    ends[k] = p.camera_b->ImgFromCam(pc);
  }
  r.p0 = ends[0];
  r.p1 = ends[1];
  r.radius = p.band_px;
  const Camera& cb = *p.camera_b;
  const Eigen::Vector2d lo = r.p0.cwiseMin(r.p1).array() - r.radius;
  const Eigen::Vector2d hi = r.p0.cwiseMax(r.p1).array() + r.radius;
  r.valid = hi.x() >= 0 && hi.y() >= 0 && lo.x() <= cb.width - 1 && lo.y() <= cb.height - 1;
  return r;
}

// Normalised epipolar line of pixel x under the 3x3 matrix M (l = M x).
Eigen::Vector3d LineOf(const cv::Mat& M, const Eigen::Vector2d& x) {
  Eigen::Vector3d l;
  for (int r = 0; r < 3; ++r)
    l(r) = M.at<double>(r, 0) * x.x() + M.at<double>(r, 1) * x.y() + M.at<double>(r, 2);
  const double n = l.head<2>().norm();
  return n > 0 ? Eigen::Vector3d(l / n) : Eigen::Vector3d::Zero();
}

Eigen::Vector2d Apply(const cv::Mat& H, const Eigen::Vector2d& x) {
  Eigen::Vector3d y;
  for (int r = 0; r < 3; ++r)
    y(r) = H.at<double>(r, 0) * x.x() + H.at<double>(r, 1) * x.y() + H.at<double>(r, 2);
  return std::abs(y.z()) > 1e-12 ? Eigen::Vector2d(y.head<2>() / y.z())
                                 : Eigen::Vector2d::Constant(-1e9);
}

}  // namespace

bool GuidedMatchingOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "guided matching: " + m;
    return false;
  };
  if (!(ratio > 0 && ratio <= 1)) return fail("ratio must be in (0, 1]");
  if (!(model_band_px > 0) || !(fine_band_px > 0) || !(coarse_band_px > 0))
    return fail("band widths must be > 0");
  if (!(prior_position_sigma_m >= 0) || !(prior_attitude_sigma_deg >= 0) ||
      !(prior_attitude_sigma_deg < 45) || !(prior_num_sigmas > 0))
    return fail("prior sigmas must be >= 0 (attitude < 45 deg), prior_num_sigmas > 0");
  if (!(max_band_fraction > 0 && max_band_fraction <= 1))
    return fail("max_band_fraction must be in (0, 1]");
  if (!(prior_relief_fraction >= 0 && prior_relief_fraction < 1))
    return fail("prior_relief_fraction must be in [0, 1)");
  if (coarse_max_keypoints < 20) return fail("coarse_max_keypoints must be >= 20");
  if (!(max_descriptor_distance >= 0)) return fail("max_descriptor_distance must be >= 0");
  if (!(junk_distance_quantile > 0 && junk_distance_quantile < 1))
    return fail("junk_distance_quantile must be in (0, 1)");
  if (!(ratio_min_radius_px >= 0)) return fail("ratio_min_radius_px must be >= 0");
  if (!(min_overlap_fraction >= 0 && min_overlap_fraction <= 1))
    return fail("min_overlap_fraction must be in [0, 1]");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  return true;
}

double JunkDescriptorDistance(const std::vector<ImageFeatures>& features,
                              const std::vector<TwoViewGeometry>& verified, double quantile) {
  size_t total = 0;
  for (const auto& g : verified) total += g.inliers.size();
  if (total == 0) return 0;
  // Each sampled inlier of a against a keypoint of b far down the list.
  const size_t stride = std::max<size_t>(1, total / 20000);
  std::vector<double> d;
  size_t k = 0;
  for (const auto& g : verified)
    for (const auto& [i, j] : g.inliers)
      if (k++ % stride == 0) {
        const ImageFeatures& a = features[g.image_a];
        const ImageFeatures& b = features[g.image_b];
        const int other = static_cast<int>((j + b.size() / 2 + k % 101) % b.size());
        if (other == j) continue;
        const double dist = DescriptorDistance(a.descriptors, i, b.descriptors, other);
        d.push_back(a.IsBinary() ? dist : std::sqrt(dist));
      }
  return Quantile(d, quantile, 0);
}

PairPrediction PairPrediction::Swapped() const {
  PairPrediction s = *this;
  std::swap(s.camera_a, s.camera_b);
  std::swap(s.a_from_world, s.b_from_world);
  return s;
}

double PriorBandPx(const GuidedMatchingOptions& o, const Camera& camera,
                   double height_above_ground_m) {
  const double h = std::max(height_above_ground_m, 1.0);
  const double band =
      o.prior_num_sigmas * camera.fx *
      std::hypot(o.prior_position_sigma_m / h, std::tan(o.prior_attitude_sigma_deg * M_PI / 180));
  return std::min(band, o.max_band_fraction * std::hypot(camera.width, camera.height));
}

double PredictedOverlap(const PairPrediction& p) {
  const Camera& ca = *p.camera_a;
  const Camera& cb = *p.camera_b;
  const double z = 0.5 * (p.ground_low_m + p.ground_high_m);
  const Eigen::Vector3d c = CenterInWorld(p.a_from_world);
  const Eigen::Quaterniond world_from_a = p.a_from_world.rotation.conjugate();
  constexpr int kGrid = 9;
  int inside = 0;
  for (int gy = 0; gy < kGrid; ++gy)
    for (int gx = 0; gx < kGrid; ++gx) {
      const Eigen::Vector2d x((ca.width - 1) * (gx + 0.5) / kGrid,
                              (ca.height - 1) * (gy + 0.5) / kGrid);
      const Eigen::Vector3d d = world_from_a * ca.CamFromImg(x);
      if (d.z() > -1e-6 || z >= c.z()) continue;
      const Eigen::Vector3d pc = p.b_from_world * (c + (z - c.z()) / d.z() * d);
      if (pc.z() <= 1e-6) continue;
      const Eigen::Vector2d y = cb.ImgFromCam(pc);
      inside += y.x() >= 0 && y.y() >= 0 && y.x() <= cb.width - 1 && y.y() <= cb.height - 1;
    }
  return double(inside) / (kGrid * kGrid);
}

TwoViewGeometry MatchGuided(const GuidedMatchingOptions& o, const MatchingOptions& verification,
                            const ImageFeatures& a, const ImageFeatures& b,
                            const PairPrediction& prediction, GuidedMatchCounts* counts,
                            std::vector<std::pair<int, int>>* putative) {
  EVORTHO_CHECK(prediction.camera_a && prediction.camera_b);
  GuidedMatchCounts gc;
  const PairPrediction swapped = prediction.Swapped();
  const RegionFn ab = [&](const Eigen::Vector2d& x) { return PredictSegment(prediction, x); };
  const RegionFn ba = [&](const Eigen::Vector2d& x) { return PredictSegment(swapped, x); };
  const double wide_cell = std::clamp(prediction.band_px, 8.0, 64.0);
  std::vector<int> all_a(a.size());
  for (size_t i = 0; i < a.size(); ++i) all_a[i] = static_cast<int>(i);
  auto finish = [&](TwoViewGeometry g, std::vector<std::pair<int, int>>&& p) {
    if (counts) *counts = gc;
    if (putative) *putative = std::move(p);
    return g;
  };
  if (prediction.band_px <= o.coarse_band_px) {
    auto p = MatchInRegions(o, a, b, all_a, ab, ba, wide_cell, &gc.final_counts);
    TwoViewGeometry g = VerifyMatches(verification, a, b, p);
    return finish(std::move(g), std::move(p));
  }
  // Coarse: an even subset of a's keypoints in the wide band.
  gc.coarse = true;
  std::vector<int> subset;
  const size_t stride =
      std::max<size_t>(1, (a.size() + o.coarse_max_keypoints - 1) / o.coarse_max_keypoints);
  for (size_t i = 0; i < a.size(); i += stride) subset.push_back(static_cast<int>(i));
  MatchStageCounts coarse_counts;
  auto pc = MatchInRegions(o, a, b, subset, ab, ba, wide_cell, &coarse_counts);
  TwoViewGeometry coarse = VerifyMatches(verification, a, b, pc);
  gc.coarse_putative = coarse.num_putative;
  gc.coarse_inliers = static_cast<int>(coarse.inliers.size());
  gc.final_counts = coarse_counts;
  if (!coarse.verified()) return finish(std::move(coarse), std::move(pc));
  // Fine: every keypoint, near the coarse fit's epipolar line inside the
  // wide band (or near its homography without a fundamental matrix).
  RegionFn fab, fba;
  if (!coarse.F.empty()) {
    const cv::Mat Ft = coarse.F.t();
    fab = [&, Ft](const Eigen::Vector2d& x) {
      Region r = PredictSegment(prediction, x);
      r.has_line = true;
      r.line = LineOf(coarse.F, x);
      r.line_band = o.fine_band_px;
      return r;
    };
    fba = [&, Ft](const Eigen::Vector2d& x) {
      Region r = PredictSegment(swapped, x);
      r.has_line = true;
      r.line = LineOf(Ft, x);
      r.line_band = o.fine_band_px;
      return r;
    };
  } else {
    const cv::Mat Hinv = coarse.H.inv();
    auto disc = [&](const Eigen::Vector2d& y) {
      Region r;
      r.valid = true;
      r.p0 = r.p1 = y;
      r.radius = o.fine_band_px;
      return r;
    };
    fab = [&, disc](const Eigen::Vector2d& x) { return disc(Apply(coarse.H, x)); };
    fba = [&, disc, Hinv](const Eigen::Vector2d& x) { return disc(Apply(Hinv, x)); };
  }
  MatchStageCounts fine_counts;
  auto pf = MatchInRegions(o, a, b, all_a, fab, fba, wide_cell, &fine_counts);
  TwoViewGeometry fine = VerifyMatches(verification, a, b, pf);
  if (!fine.verified() || fine.inliers.size() < coarse.inliers.size())
    return finish(std::move(coarse), std::move(pc));
  gc.final_counts = fine_counts;
  return finish(std::move(fine), std::move(pf));
}

PairOutcome OutcomeOf(const TwoViewGeometry& g, const MatchingOptions& verification) {
  if (g.verified()) return PairOutcome::kVerified;
  return g.num_putative < verification.min_inliers ? PairOutcome::kTooFewPutative
                                                   : PairOutcome::kFailedVerification;
}

void LogUnguidedAttempts(const MatchingOptions& verification,
                         const std::vector<TwoViewGeometry>& verified,
                         const std::vector<TwoViewGeometry>& failed,
                         std::vector<PairAttempt>* attempts) {
  for (const auto* list : {&verified, &failed})
    for (const TwoViewGeometry& g : *list) {
      PairAttempt at;
      at.image_a = g.image_a;
      at.image_b = g.image_b;
      at.stage = MatchStage::kUnguided;
      at.outcome = OutcomeOf(g, verification);
      at.num_putative = g.num_putative;
      at.num_inliers = std::max(g.num_homography_inliers, g.num_fundamental_inliers);
      attempts->push_back(at);
    }
}

bool PriorPrediction(const GuidedMatchingOptions& o, const Scene& scene, int a, int b,
                     double ground_up_m, PairPrediction* p) {
  const Image& ia = scene.images[a];
  const Image& ib = scene.images[b];
  if (!ia.HasPose() || !ib.HasPose()) return false;
  const double ha = CenterInWorld(ia.cam_from_world).z() - ground_up_m;
  const double hb = CenterInWorld(ib.cam_from_world).z() - ground_up_m;
  if (!(ha > 1) || !(hb > 1)) return false;
  p->camera_a = &scene.cameras.at(ia.camera_id);
  p->camera_b = &scene.cameras.at(ib.camera_id);
  p->a_from_world = ia.cam_from_world;
  p->b_from_world = ib.cam_from_world;
  const double relief = o.prior_relief_fraction * 0.5 * (ha + hb);
  p->ground_low_m = ground_up_m - relief;
  p->ground_high_m = ground_up_m + relief;
  p->band_px = std::max(PriorBandPx(o, *p->camera_a, ha), PriorBandPx(o, *p->camera_b, hb));
  return true;
}

PriorGuidedSummary MatchFailedPairsByPriors(const GuidedMatchingOptions& o,
                                            const MatchingOptions& verification,
                                            const std::vector<ImageFeatures>& features,
                                            const Scene& scene,
                                            const std::vector<TwoViewGeometry>& failed,
                                            std::vector<TwoViewGeometry>* geometries,
                                            std::vector<PairAttempt>* attempts) {
  std::string err;
  if (!o.Check(&err) || !verification.Check(&err)) throw Error(err);
  Timer timer;
  PriorGuidedSummary s;
  s.num_failed = static_cast<int>(failed.size());
  GuidedMatchingOptions go = o;
  if (go.max_descriptor_distance <= 0)
    go.max_descriptor_distance =
        JunkDescriptorDistance(features, *geometries, go.junk_distance_quantile);
  s.max_descriptor_distance = go.max_descriptor_distance;
  const int m = s.num_failed;
  std::vector<PairPrediction> predictions(m);
  std::vector<char> has_prediction(m, 0);
  std::vector<double> overlap(m, 0);
  for (int k = 0; k < m && scene.ground_up_m; ++k) {
    has_prediction[k] = PriorPrediction(o, scene, failed[k].image_a, failed[k].image_b,
                                        *scene.ground_up_m, &predictions[k]);
    if (has_prediction[k])
      overlap[k] =
          std::max(PredictedOverlap(predictions[k]), PredictedOverlap(predictions[k].Swapped()));
  }
  std::vector<TwoViewGeometry> results(m);
  std::vector<char> tried(m, 0);
  const int threads = o.num_threads > 0 ? o.num_threads : omp_get_max_threads();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int k = 0; k < m; ++k) {
    if (!has_prediction[k] || overlap[k] < o.min_overlap_fraction) continue;
    tried[k] = 1;
    results[k] = MatchGuided(go, verification, features[failed[k].image_a],
                             features[failed[k].image_b], predictions[k]);
    results[k].image_a = failed[k].image_a;
    results[k].image_b = failed[k].image_b;
  }
  for (int k = 0; k < m; ++k) {
    PairAttempt at;
    at.image_a = failed[k].image_a;
    at.image_b = failed[k].image_b;
    at.stage = MatchStage::kPriorGuided;
    if (!has_prediction[k]) {
      ++s.num_no_pose;
      continue;  // nothing tried
    }
    if (!tried[k]) {
      ++s.num_no_overlap;
      at.outcome = PairOutcome::kNoPredictedOverlap;
      if (attempts) attempts->push_back(at);
      continue;
    }
    ++s.num_tried;
    const TwoViewGeometry& g = results[k];
    at.outcome = OutcomeOf(g, verification);
    at.num_putative = g.num_putative;
    at.num_inliers = std::max(g.num_homography_inliers, g.num_fundamental_inliers);
    if (attempts) attempts->push_back(at);
    if (!g.verified()) continue;
    ++s.num_recovered;
    s.num_inlier_matches += g.inliers.size();
    geometries->push_back(std::move(results[k]));
  }
  s.seconds = timer.ElapsedSeconds();
  LogInfo("matching", Str() << "guided by the direct poses: " << s.num_recovered << " of "
                            << s.num_tried << " lost pairs recovered (" << s.num_inlier_matches
                            << " inliers; " << s.num_no_overlap << " without predicted overlap, "
                            << s.num_no_pose << " without a pose; descriptor distance <= "
                            << s.max_descriptor_distance << "), " << s.seconds << " s");
  return s;
}

}  // namespace evortho
