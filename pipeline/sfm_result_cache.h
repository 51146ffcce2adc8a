// The SfM result of a build cached in the work folder (issue 18): a rerun
// after a kill with the same inputs and options takes the refined cameras,
// poses, sparse points and the SfM report from <work>/sfm/result.bin
// instead of running SfM again. Keyed by sfm/stage_keys.h SfmResultKey;
// written atomically with a checksum (io/stage_cache.h).
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "core/scene.h"
#include "io/stage_cache.h"
#include "pipeline/build.h"

namespace evortho {

// Stores what SfM changed from `before` (the scene it was given) to `after`
// (cameras, which images were kept, their poses and pose sources, points,
// ground height) and its report. `after` must be `before` with images
// possibly dropped (SfmOptions::drop_unregistered), in order. `direct`: the
// summary of the direct poses SfM set (SfmOptions::direct_from_matches), or
// null.
void WriteSfmResultCache(const std::string& path, uint64_t key, const SfmReport& report,
                         const Scene& before, const Scene& after,
                         const DirectGeorefSummary* direct = nullptr);

// On kOk: `report` is the cached report, `scene` (the same `before`) gets
// the cached changes. A failed SfM is cached too (report only; the scene is
// left as it is). `direct` (optional) gets the cached direct summary or
// nullopt. Other outcomes leave all untouched.
CacheReadOutcome ReadSfmResultCache(const std::string& path, uint64_t key, SfmReport* report,
                                    Scene* scene, std::string* why = nullptr,
                                    std::optional<DirectGeorefSummary>* direct = nullptr);

}  // namespace evortho
