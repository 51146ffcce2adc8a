#include "sfm/match_stage.h"

#include "core/error.h"
#include "core/logging.h"
#include "sfm/reconstruction.h"
#include "sfm/stage_keys.h"

namespace evortho {
namespace {

constexpr char kMagic[9] = "EVMATCH2";

void PutMat(const cv::Mat& m, CacheWriter* w) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  w->Put<int32_t>(c.rows);
  w->Put<int32_t>(c.cols);
  w->Put<int32_t>(c.type());
  w->PutString(std::string(reinterpret_cast<const char*>(c.data), c.total() * c.elemSize()));
}

cv::Mat GetMat(CacheReader* r) {
  const int rows = r->Get<int32_t>(), cols = r->Get<int32_t>(), type = r->Get<int32_t>();
  const std::string data = r->GetString();
  if (!r->ok() || rows < 0 || cols < 0 || (type != CV_64F && rows * cols > 0)) return {};
  if (rows * cols == 0) return cv::Mat();
  cv::Mat m(rows, cols, type);
  if (data.size() != m.total() * m.elemSize()) return cv::Mat();
  std::memcpy(m.data, data.data(), data.size());
  return m;
}

void PutPairs(const std::vector<std::pair<int, int>>& pairs, CacheWriter* w) {
  std::vector<int32_t> flat;
  flat.reserve(2 * pairs.size());
  for (const auto& [a, b] : pairs) {
    flat.push_back(a);
    flat.push_back(b);
  }
  w->PutVector(flat);
}

std::vector<std::pair<int, int>> GetPairs(CacheReader* r) {
  const std::vector<int32_t> flat = r->GetVector<int32_t>();
  std::vector<std::pair<int, int>> pairs(flat.size() / 2);
  for (size_t i = 0; i < pairs.size(); ++i) pairs[i] = {flat[2 * i], flat[2 * i + 1]};
  return pairs;
}

}  // namespace

void WriteMatchCache(const std::string& path, uint64_t key, const MatchStageResult& m) {
  CacheWriter w;
  PutPairs(m.pairs, &w);
  w.Put(m.pair_summary);
  w.Put<uint64_t>(m.geometries.size());
  w.Put<int32_t>(m.num_unguided);
  for (const TwoViewGeometry& g : m.geometries) {
    w.Put<int32_t>(g.image_a);
    w.Put<int32_t>(g.image_b);
    w.Put<int32_t>(g.num_putative);
    w.Put(g.model);
    w.Put<int32_t>(g.num_homography_inliers);
    w.Put<int32_t>(g.num_fundamental_inliers);
    PutMat(g.H, &w);
    PutMat(g.F, &w);
    PutPairs(g.inliers, &w);
  }
  w.Put(m.matching);
  w.Put(m.prior_guided);
  w.PutVector(m.attempts);
  WriteStageCache(path, kMagic, key, w.bytes());
}

CacheReadOutcome ReadMatchCache(const std::string& path, uint64_t key, MatchStageResult* m,
                                std::string* why) {
  std::string payload;
  const CacheReadOutcome outcome = ReadStageCache(path, kMagic, key, &payload, why);
  if (outcome != CacheReadOutcome::kOk) return outcome;
  CacheReader r(payload);
  MatchStageResult out;
  out.pairs = GetPairs(&r);
  out.pair_summary = r.Get<PairSelectionSummary>();
  const uint64_t n = r.GetCount(6 * sizeof(int32_t));
  out.num_unguided = r.Get<int32_t>();
  for (uint64_t i = 0; i < n && r.ok(); ++i) {
    TwoViewGeometry g;
    g.image_a = r.Get<int32_t>();
    g.image_b = r.Get<int32_t>();
    g.num_putative = r.Get<int32_t>();
    g.model = r.Get<TwoViewModel>();
    g.num_homography_inliers = r.Get<int32_t>();
    g.num_fundamental_inliers = r.Get<int32_t>();
    g.H = GetMat(&r);
    g.F = GetMat(&r);
    g.inliers = GetPairs(&r);
    out.geometries.push_back(std::move(g));
  }
  out.matching = r.Get<MatchingSummary>();
  out.prior_guided = r.Get<PriorGuidedSummary>();
  out.attempts = r.GetVector<PairAttempt>();
  if (!r.ok() || !r.AtEnd() || out.num_unguided < 0 ||
      out.num_unguided > static_cast<int>(out.geometries.size())) {
    if (why) *why = "malformed content";
    return CacheReadOutcome::kCorrupt;
  }
  *m = std::move(out);
  return CacheReadOutcome::kOk;
}

MatchStageResult MatchOrResume(const SfmOptions& options,
                               const std::vector<ImageFeatures>& features, const Scene& scene,
                               const UnguidedHook& after_unguided) {
  MatchStageResult m;
  uint64_t key = 0;
  if (!options.work_dir.empty()) {
    m.cache_path = options.work_dir + "/sfm/matches.bin";
    key = MatchStageKey(options, scene);
    if (options.read_cache) {
      std::string why;
      MatchStageResult cached;
      const CacheReadOutcome outcome = ReadMatchCache(m.cache_path, key, &cached, &why);
      if (outcome == CacheReadOutcome::kOk) {
        cached.resumed = true;
        cached.cache_path = m.cache_path;
        LogInfo("matching",
                Str() << "resumed: " << cached.geometries.size() << " verified pairs of "
                      << cached.pairs.size() << " from " << m.cache_path << " (saved "
                      << cached.matching.seconds + cached.prior_guided.seconds << " s)");
        if (after_unguided)
          after_unguided(std::vector<TwoViewGeometry>(
              cached.geometries.begin(), cached.geometries.begin() + cached.num_unguided));
        return cached;
      }
      if (outcome == CacheReadOutcome::kCorrupt)
        LogWarning("matching", Str() << "ignoring the match cache " << m.cache_path << " (" << why
                                     << "): matching again");
      else if (outcome == CacheReadOutcome::kStale)
        LogInfo("matching",
                Str() << "match cache " << m.cache_path << " is for " << why << ": matching again");
    }
  }
  m.pairs = SelectPairs(options.pairs, scene, &m.pair_summary);
  std::vector<TwoViewGeometry> failed;
  m.geometries = MatchPairs(options.matching, features, m.pairs, &m.matching, &failed);
  LogUnguidedAttempts(options.matching, m.geometries, failed, &m.attempts);
  m.num_unguided = static_cast<int>(m.geometries.size());
  if (after_unguided) after_unguided(m.geometries);
  ThrowIfCancelled();
  if (options.guided_prior_matching)
    m.prior_guided = MatchFailedPairsByPriors(options.guided, options.matching, features, scene,
                                              failed, &m.geometries, &m.attempts);
  ThrowIfCancelled();
  if (!m.cache_path.empty()) {
    try {
      WriteMatchCache(m.cache_path, key, m);
    } catch (const Error& e) {
      LogWarning("matching", Str() << "match cache not written: " << e.what());
    }
  }
  return m;
}

}  // namespace evortho
