// Cache keys of the SfM stages (issue 18, resuming after a kill): 64-bit
// hashes of everything that determines a stage's result, so that a cached
// result is used only for the same inputs and options. Any change of an
// image file (path, size, mtime) or its pixels, a prior (GNSS, given
// attitude, range, ground height), a camera, a control point or an option
// that changes the result gives another key. Thread counts and the work
// folder are left out: the result does not depend on them.
#pragma once

#include <cstdint>

#include "core/scene.h"

namespace evortho {

struct SfmOptions;

// Stages 1-3b (features, pairs, matching and verification, prior-guided
// matching): the scene as SfM receives it and the options of those stages.
uint64_t MatchStageKey(const SfmOptions& options, const Scene& scene);

// The whole SfM result: the same scene and every SfM option.
uint64_t SfmResultKey(const SfmOptions& options, const Scene& scene);

}  // namespace evortho
