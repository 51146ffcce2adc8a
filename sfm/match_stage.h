// Stages 2-3b of SfM as one resumable step: pair selection, descriptor
// matching with geometric verification, and lost pairs matched again in
// bands of the direct poses. The verified pairs and every attempt are
// cached in the work folder (io/stage_cache.h, key sfm/stage_keys.h), so a
// rerun after a kill does not match again.
#pragma once

#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/scene.h"
#include "io/stage_cache.h"
#include "sfm/guided_matching.h"
#include "sfm/matching.h"
#include "sfm/pair_selection.h"
#include "sfm/registration_report.h"

namespace evortho {

struct SfmOptions;

// What the later stages need from matching, and its summaries.
struct MatchStageResult {
  std::vector<std::pair<int, int>> pairs;  // candidate pairs
  PairSelectionSummary pair_summary;
  std::vector<TwoViewGeometry> geometries;  // verified, unguided then guided
  int num_unguided = 0;                     // the first ones of `geometries`
  MatchingSummary matching;
  PriorGuidedSummary prior_guided;
  std::vector<PairAttempt> attempts;  // every pair tried (registration report)
  bool resumed = false;               // read from the cache
  std::string cache_path;             // empty: no cache
};

// Runs stages 2-3b on `scene` (as SfM receives it) and `features`, or reads
// their result from `<options.work_dir>/sfm/matches.bin` when it was written
// for the same inputs and options (and options.read_cache). A stale cache is
// replaced; a corrupt one is reported with a warning, ignored and replaced.
// `after_unguided` (optional) is called with the unguided verified pairs
// (computed or resumed) before stage 3b; it may change `scene` (stage 3a
// poses it), which the key does not see: it is taken before the call.
using UnguidedHook = std::function<void(const std::vector<TwoViewGeometry>& unguided)>;
MatchStageResult MatchOrResume(const SfmOptions& options,
                               const std::vector<ImageFeatures>& features, const Scene& scene,
                               const UnguidedHook& after_unguided = nullptr);

// The cache file I/O (binary); Read returns kOk only for an intact file
// written under `key`.
void WriteMatchCache(const std::string& path, uint64_t key, const MatchStageResult& result);
CacheReadOutcome ReadMatchCache(const std::string& path, uint64_t key, MatchStageResult* result,
                                std::string* why = nullptr);

}  // namespace evortho
