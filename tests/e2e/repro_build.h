// A small synthetic survey built through the public API (pipeline/evortho.h),
// and checksums of what a build writes: the mosaic's pixels and georeference,
// and the report without its timings. Shared by the determinism,
// concurrency and soak tests and by bench/soak_bench.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pipeline/evortho.h"

namespace evortho::testing {

struct ReproScene {
  Camera camera;
  std::vector<Frame> frames;
};

// Two strips of `per_strip` colour frames over a textured plane (tests/sfm/
// synthetic.h), GNSS = the true centres.
ReproScene MakeReproScene(int per_strip = 6, int width = 480, int height = 360);

struct BuildChecksums {
  uint64_t mosaic = 0;  // FNV-1a of size, geotransform, CRS and all pixels
  std::string report;   // report.json without timings, memory and paths
  std::string mode_used;
  bool operator==(const BuildChecksums& o) const {
    return mosaic == o.mosaic && report == o.report && mode_used == o.mode_used;
  }
};

// Builds `scene` with SfM into `dir`/m.tif (work folder `dir`/work) at
// 0.1 m/px; `threads` > 0 sets the OpenMP threads of this build (a per-call
// context; the calling thread's setting comes back afterwards).
BuildChecksums BuildAndHash(const ReproScene& scene, const std::string& dir, int threads = 0);
// The same under `context` (its sink, cancel flag and threads).
BuildChecksums BuildAndHash(const CallContext& context, const ReproScene& scene,
                            const std::string& dir);

// Hash of a GeoTIFF's size, geotransform, CRS and pixels (GDAL).
uint64_t HashMosaic(const std::string& path);

// report.json with every key that holds a time, a memory figure or a path
// removed, dumped compactly.
std::string ReportWithoutTimings(const std::string& json_path);

// Resident set size of this process now (bytes; /proc/self/statm).
int64_t CurrentRssBytes();

// Bytes the process has allocated and not freed (glibc mallinfo2: in-use
// chunks of every arena plus mmapped blocks; under ASan its allocator's
// count, without the quarantine): what a leak grows, without the free memory
// the allocator keeps in its arenas.
int64_t HeapInUseBytes();

}  // namespace evortho::testing
