#include "sfm/matching.h"

#include <malloc.h>

#include <omp.h>
#include <time.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include <opencv2/features2d.hpp>
#include <opencv2/flann.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/seed.h"

namespace evortho {
namespace {

// One FLANN index per image, built once and queried by every pair.
struct FlannIndex {
  std::unique_ptr<cv::flann::Index> index;
  cv::Mat data;  // must outlive the index
};

std::unique_ptr<FlannIndex> BuildIndex(const MatchingOptions& o, const ImageFeatures& f) {
  auto idx = std::make_unique<FlannIndex>();
  if (f.size() < 2) return idx;
  idx->data = f.descriptors;
  if (o.brute_force) return idx;  // exact search needs the data only
  // The trees are random: seed them from the descriptors, not from the
  // state of whichever thread builds this index.
  const ScopedCvRngSeed seed(SeedFromMat(f.descriptors));
  if (f.IsBinary()) {
    const cv::flann::LshIndexParams params(o.lsh_tables, o.lsh_key_bits, o.lsh_probe_level);
    idx->index = std::make_unique<cv::flann::Index>(idx->data, params, cvflann::FLANN_DIST_HAMMING);
  } else {
    const cv::flann::KDTreeIndexParams params(o.kd_trees);
    idx->index = std::make_unique<cv::flann::Index>(idx->data, params, cvflann::FLANN_DIST_L2);
  }
  return idx;
}

// Exact two nearest neighbours (cv::BFMatcher); its L2 distances are not
// squared.
std::vector<int> RatioMatchesExact(const MatchingOptions& o, const cv::Mat& train,
                                   const cv::Mat& query, bool binary) {
  std::vector<int> best(query.rows, -1);
  if (train.rows < 2 || query.rows == 0) return best;
  cv::BFMatcher bf(binary ? cv::NORM_HAMMING : cv::NORM_L2);
  std::vector<std::vector<cv::DMatch>> knn;
  bf.knnMatch(query, train, knn, 2);
  for (int i = 0; i < static_cast<int>(knn.size()); ++i) {
    const auto& m = knn[i];
    if (m.empty()) continue;
    if (m.size() < 2 || m[0].distance < o.ratio * m[1].distance)
      best[m[0].queryIdx] = m[0].trainIdx;
  }
  return best;
}

// Best match in `index` for each row of `query` passing the ratio test, -1
// otherwise.
std::vector<int> RatioMatches(const MatchingOptions& o, const FlannIndex& index,
                              const cv::Mat& query, bool binary) {
  if (o.brute_force) return RatioMatchesExact(o, index.data, query, binary);
  std::vector<int> best(query.rows, -1);
  if (!index.index || query.rows == 0) return best;
  cv::Mat indices, dists;
  const int base_checks = o.min_checks;
  const int checks =
      binary ? base_checks
             : std::max(base_checks, static_cast<int>(std::lround(o.checks_per_1000_descriptors *
                                                                  index.data.rows / 1000.0)));
  {
    // FLANN's defaults for the rest (eps 0, sorted).
    const cv::flann::SearchParams search(checks);
    index.index->knnSearch(query, indices, dists, 2, search);
  }
  cv::Mat d;
  dists.convertTo(d, CV_64F);
  // L2 distances from FLANN are squared; Hamming distances are not.
  const double r = binary ? o.ratio : o.ratio * o.ratio;
  for (int i = 0; i < query.rows; ++i) {
    const int j0 = indices.at<int>(i, 0), j1 = indices.at<int>(i, 1);
    if (j0 < 0) continue;
    if (j1 < 0 || d.at<double>(i, 0) < r * d.at<double>(i, 1)) best[i] = j0;
  }
  return best;
}

std::vector<std::pair<int, int>> MatchWithIndexes(const MatchingOptions& o, const ImageFeatures& a,
                                                  const FlannIndex& ia, const ImageFeatures& b,
                                                  const FlannIndex& ib,
                                                  MatchStageCounts* counts = nullptr) {
  std::vector<std::pair<int, int>> out;
  MatchStageCounts c;
  c.num_a = static_cast<int>(a.size());
  c.num_b = static_cast<int>(b.size());
  if (counts) *counts = c;
  if (a.size() < 2 || b.size() < 2 || a.IsBinary() != b.IsBinary() ||
      a.descriptors.cols != b.descriptors.cols)
    return out;
  const std::vector<int> ab = RatioMatches(o, ib, a.descriptors, a.IsBinary());
  std::vector<int> ba;
  if (o.mutual_check) ba = RatioMatches(o, ia, b.descriptors, b.IsBinary());
  for (int i = 0; i < static_cast<int>(ab.size()); ++i) {
    const int j = ab[i];
    if (j < 0) continue;
    ++c.ratio_ab;
    if (o.mutual_check && ba[j] != i) continue;
    out.emplace_back(i, j);
  }
  for (int v : ba) c.ratio_ba += v >= 0;
  c.mutual = static_cast<int>(out.size());
  if (counts) *counts = c;
  return out;
}

double ThreadCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

}  // namespace

bool MatchingOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "matching: " + m;
    return false;
  };
  if (!(ratio > 0 && ratio <= 1)) return fail("ratio must be in (0, 1]");
  if (kd_trees < 1 || lsh_tables < 1 || lsh_key_bits < 1 || lsh_key_bits > 32 ||
      lsh_probe_level < 0 || min_checks < 1)
    return fail(
        "FLANN parameters out of range (kd_trees, lsh_tables >= 1, lsh_key_bits in [1, 32], "
        "lsh_probe_level >= 0, min_checks >= 1)");
  if (!(checks_per_1000_descriptors >= 0)) return fail("checks_per_1000_descriptors must be >= 0");
  if (!(ransac_threshold_px > 0)) return fail("ransac_threshold_px must be > 0");
  if (!(ransac_confidence > 0 && ransac_confidence < 1))
    return fail("ransac_confidence must be in (0, 1)");
  if (ransac_max_iterations < 1) return fail("ransac_max_iterations must be >= 1");
  if (min_inliers < 8) return fail("min_inliers must be >= 8");
  if (!(min_inlier_ratio >= 0 && min_inlier_ratio <= 1))
    return fail("min_inlier_ratio must be in [0, 1]");
  if (num_threads < 0) return fail("num_threads must be >= 0");
  return true;
}

std::vector<std::pair<int, int>> MatchDescriptors(const MatchingOptions& options,
                                                  const ImageFeatures& a, const ImageFeatures& b,
                                                  MatchStageCounts* counts) {
  auto ia = BuildIndex(options, a);
  auto ib = BuildIndex(options, b);
  return MatchWithIndexes(options, a, *ia, b, *ib, counts);
}

TwoViewGeometry VerifyMatches(const MatchingOptions& o, const ImageFeatures& a,
                              const ImageFeatures& b,
                              const std::vector<std::pair<int, int>>& putative) {
  TwoViewGeometry g;
  g.num_putative = static_cast<int>(putative.size());
  if (g.num_putative < o.min_inliers) return g;
  std::vector<cv::Point2f> pa, pb;
  pa.reserve(putative.size());
  pb.reserve(putative.size());
  for (const auto& m : putative) {
    pa.emplace_back(a.keypoints[m.first].x(), a.keypoints[m.first].y());
    pb.emplace_back(b.keypoints[m.second].x(), b.keypoints[m.second].y());
  }
  std::vector<uchar> mask_h, mask_f;
  try {
    g.H = cv::findHomography(pa, pb, o.ransac_method, o.ransac_threshold_px, mask_h,
                             o.ransac_max_iterations, o.ransac_confidence);
  } catch (const cv::Exception&) {
    g.H.release();
  }
  try {
    g.F = cv::findFundamentalMat(pa, pb, o.ransac_method, o.ransac_threshold_px,
                                 o.ransac_confidence, o.ransac_max_iterations, mask_f);
  } catch (const cv::Exception&) {
    g.F.release();
  }
  if (g.H.rows == 3 && g.H.cols == 3)
    g.num_homography_inliers = cv::countNonZero(mask_h);
  else
    g.H.release();
  if (g.F.rows == 3 && g.F.cols == 3)
    g.num_fundamental_inliers = cv::countNonZero(mask_f);
  else
    g.F.release();
  const bool use_h =
      g.num_homography_inliers > 0 && g.num_homography_inliers >= g.num_fundamental_inliers;
  const int best = use_h ? g.num_homography_inliers : g.num_fundamental_inliers;
  const std::vector<uchar>& mask = use_h ? mask_h : mask_f;
  if (best < o.min_inliers || best < o.min_inlier_ratio * g.num_putative) return g;
  g.model = use_h ? TwoViewModel::kHomography : TwoViewModel::kFundamental;
  for (size_t k = 0; k < putative.size(); ++k)
    if (mask[k]) g.inliers.push_back(putative[k]);
  return g;
}

std::vector<TwoViewGeometry> MatchPairs(const MatchingOptions& options,
                                        const std::vector<ImageFeatures>& features,
                                        const std::vector<std::pair<int, int>>& pairs,
                                        MatchingSummary* summary,
                                        std::vector<TwoViewGeometry>* failed) {
  std::string err;
  if (!options.Check(&err)) throw Error(err);
  Timer timer;
  const int n = static_cast<int>(features.size());
  const int threads = options.num_threads > 0 ? options.num_threads : omp_get_max_threads();
  // Indexes only for images that appear in a pair.
  std::vector<char> used(n, 0);
  for (const auto& p : pairs) {
    EVORTHO_CHECK(p.first >= 0 && p.first < n && p.second >= 0 && p.second < n);
    used[p.first] = used[p.second] = 1;
  }
  std::vector<std::unique_ptr<FlannIndex>> indexes(n);
  const std::shared_ptr<ProgressSink> sink = Sink();  // workers do not see the caller's
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int i = 0; i < n; ++i)
    if (used[i] && !sink->IsCancelled()) indexes[i] = BuildIndex(options, features[i]);
  ThrowIfCancelled();

  std::vector<TwoViewGeometry> results(pairs.size());
  ProgressCounter progress("matching", static_cast<int64_t>(pairs.size()));
  double cpu_match = 0, cpu_verify = 0;
#pragma omp parallel for schedule(dynamic) num_threads(threads) reduction(+ : cpu_match, cpu_verify)
  for (int k = 0; k < static_cast<int>(pairs.size()); ++k) {
    if (progress.sink()->IsCancelled()) continue;  // no throw inside OpenMP: skip, throw after
    const int a = pairs[k].first, b = pairs[k].second;
    const double t0 = ThreadCpuSeconds();
    const auto putative =
        MatchWithIndexes(options, features[a], *indexes[a], features[b], *indexes[b]);
    const double t1 = ThreadCpuSeconds();
    results[k] = VerifyMatches(options, features[a], features[b], putative);
    cpu_match += t1 - t0;
    cpu_verify += ThreadCpuSeconds() - t1;
    results[k].image_a = a;
    results[k].image_b = b;
    progress.Step();
  }
  ThrowIfCancelled();
  progress.Finish();
  std::vector<TwoViewGeometry> verified;
  MatchingSummary s;
  s.num_pairs = static_cast<int>(pairs.size());
  std::vector<int> counts;
  if (failed) failed->clear();
  for (auto& g : results) {
    if (!g.verified()) {
      if (failed) failed->push_back(std::move(g));
      continue;
    }
    s.num_homography += g.model == TwoViewModel::kHomography;
    s.num_inlier_matches += g.inliers.size();
    counts.push_back(static_cast<int>(g.inliers.size()));
    verified.push_back(std::move(g));
  }
  s.num_verified = static_cast<int>(verified.size());
  if (!counts.empty()) {
    std::nth_element(counts.begin(), counts.begin() + counts.size() / 2, counts.end());
    s.median_inliers = counts[counts.size() / 2];
  }
  // The FLANN indexes are gone: give their memory back to the system
  // rather than keep it resident in glibc's arenas through the adjustment.
  indexes.clear();
  malloc_trim(0);
  s.seconds = timer.ElapsedSeconds();
  LogInfo("matching", Str() << s.num_verified << " of " << s.num_pairs << " pairs verified ("
                            << s.num_homography << " homography), median " << s.median_inliers
                            << " inliers, " << s.seconds << " s (CPU: descriptors " << cpu_match
                            << " s, verification " << cpu_verify << " s)");
  if (summary) *summary = s;
  return verified;
}

}  // namespace evortho
