// Long-run and load: builds through the public API, repeated in one process
// and run concurrently, give the same result as one build and do not grow
// the process (bench/soak_bench runs the 50-build version).
#include <gtest/gtest.h>
#include <malloc.h>

#include <filesystem>
#include <thread>

#include "core/logging.h"
#include "tests/e2e/repro_build.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(Soak, RepeatedBuildsInOneProcessAreEqualAndDoNotGrow) {
  const testing::ReproScene scene = testing::MakeReproScene(4, 320, 240);
  testing::TempDir tmp("soak");
  constexpr int kRuns = 6;
  testing::BuildChecksums first;
  int64_t heap_first = 0, rss_first = 0, heap_last = 0, rss_last = 0;
  for (int run = 0; run < kRuns; ++run) {
    const std::string dir = tmp.Join("run" + std::to_string(run));
    const testing::BuildChecksums c = testing::BuildAndHash(scene, dir);
    std::filesystem::remove_all(dir);
    // What the process holds, not what glibc keeps cached in its arenas
    // (untrimmed, the RSS flips between two levels 40 MB apart run to run).
    malloc_trim(0);
    heap_last = testing::HeapInUseBytes();
    rss_last = testing::CurrentRssBytes();
    if (run == 0) {
      first = c;
      heap_first = heap_last;
      rss_first = rss_last;
    } else {
      EXPECT_EQ(c.mosaic, first.mosaic) << "run " << run;
      EXPECT_EQ(c.report, first.report) << "run " << run;
    }
  }
  const std::string figures = Str() << "heap in use " << heap_first / 1048576.0 << " -> "
                                    << heap_last / 1048576.0 << " MB, RSS " << rss_first / 1048576.0
                                    << " -> " << rss_last / 1048576.0 << " MB after run 1 -> " << kRuns;
  // A leak grows the heap in use. The RSS also carries the arenas glibc
  // creates for OpenMP threads as they contend: a one-time step of up to
  // ~5 % after the first run, then flat (bench/soak_bench, 50 runs).
  RecordProperty("figures", figures);
  EXPECT_LE(heap_last, heap_first * 1.05) << figures;
  EXPECT_LE(rss_last, rss_first * 1.10) << figures;
}

TEST(Soak, TwoConcurrentBuildsEqualOneAfterAnother) {
  const testing::ReproScene scene = testing::MakeReproScene(4, 320, 240);
  testing::TempDir tmp("concurrent");
  const testing::BuildChecksums alone = testing::BuildAndHash(scene, tmp.Join("alone"));
  testing::BuildChecksums a, b;
  std::string error_a, error_b;
  auto run = [&](const std::string& dir, testing::BuildChecksums* out, std::string* error) {
    try {
      *out = testing::BuildAndHash(scene, dir);
    } catch (const std::exception& e) {
      *error = e.what();
    }
  };
  std::thread ta(run, tmp.Join("a"), &a, &error_a);
  std::thread tb(run, tmp.Join("b"), &b, &error_b);
  ta.join();
  tb.join();
  ASSERT_EQ(error_a, "");
  ASSERT_EQ(error_b, "");
  EXPECT_EQ(a.mosaic, alone.mosaic);
  EXPECT_EQ(a.report, alone.report);
  EXPECT_EQ(b.mosaic, alone.mosaic);
  EXPECT_EQ(b.report, alone.report);
}

}  // namespace
}  // namespace evortho
