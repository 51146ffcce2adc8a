// Soak: builds the same synthetic survey N times in one process through the
// public API (tests/e2e/repro_build.h) and prints, per run, the wall time,
// the resident set size after the run and whether the mosaic and report
// equal the first run's. Exit 1 when a run differs or the RSS after the
// last run exceeds the RSS after the first by more than --rss-tolerance.
//
//   soak_bench [--runs 50] [--frames-per-strip 6] [--width 480] [--rss-tolerance 0.05]
//       [--quiet]
#include <malloc.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include <CLI/CLI.hpp>

#include "core/logging.h"
#include "tests/e2e/repro_build.h"

using namespace evortho;

namespace {
class QuietSink : public ProgressSink {
 public:
  void Log(LogLevel level, const std::string& stage, const std::string& message) override {
    if (level >= LogLevel::kWarning)
      std::fprintf(stderr, "[%s] %s\n", stage.c_str(), message.c_str());
  }
  void Progress(const std::string&, int64_t, int64_t) override {}
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app("build the same small survey N times in one process; report RSS and equality");
  int runs = 50, per_strip = 6, width = 480;
  double tolerance = 0.05;
  bool quiet = false;
  std::string dir = (std::filesystem::temp_directory_path() / "evortho_soak").string();
  app.add_option("--runs", runs, "number of builds")->check(CLI::PositiveNumber);
  app.add_option("--frames-per-strip", per_strip, "frames per strip (two strips)")
      ->check(CLI::Range(3, 50));
  app.add_option("--width", width, "frame width (px; height = 3/4 of it)")
      ->check(CLI::Range(160, 4000));
  app.add_option("--rss-tolerance", tolerance, "allowed RSS growth after the first run (fraction)");
  app.add_option("--dir", dir, "scratch folder (removed between runs)");
  app.add_flag("--quiet", quiet, "only warnings from the builds");
  CLI11_PARSE(app, argc, argv);
  if (quiet) SetSink(std::make_shared<QuietSink>());

  const testing::ReproScene scene = testing::MakeReproScene(per_strip, width, width * 3 / 4);
  testing::BuildChecksums first;
  int64_t rss_first = 0, rss_last = 0, heap_first = 0, heap_last = 0;
  int differing = 0;
  std::printf("run,seconds,rss_mb,rss_trimmed_mb,heap_in_use_mb,same\n");
  for (int run = 0; run < runs; ++run) {
    const std::string run_dir = dir + "/run";
    Timer t;
    const testing::BuildChecksums c = testing::BuildAndHash(scene, run_dir);
    const double seconds = t.ElapsedSeconds();
    std::filesystem::remove_all(run_dir);
    const int64_t rss = testing::CurrentRssBytes();
    malloc_trim(0);  // what stays after the allocator returns its free pages
    rss_last = testing::CurrentRssBytes();
    const int64_t heap = testing::HeapInUseBytes();
    heap_last = heap;
    if (run == 0) {
      first = c;
      rss_first = rss_last;
      heap_first = heap;
    }
    const bool same = c == first;
    differing += !same;
    std::printf("%d,%.2f,%.1f,%.1f,%.1f,%s\n", run + 1, seconds, rss / 1048576.0,
                rss_last / 1048576.0, heap / 1048576.0, same ? "yes" : "NO");
    std::fflush(stdout);
  }
  std::filesystem::remove_all(dir);
  const double growth = double(rss_last) / rss_first - 1;
  std::printf(
      "# %d runs: %d differ from the first; RSS (after malloc_trim) %.1f MB after run 1, "
      "%.1f MB after run %d (%+.1f %%); heap in use %.1f -> %.1f MB (%+.1f %%)\n",
      runs, differing, rss_first / 1048576.0, rss_last / 1048576.0, runs, 100 * growth,
      heap_first / 1048576.0, heap_last / 1048576.0, 100 * (double(heap_last) / heap_first - 1));
  return differing == 0 && growth <= tolerance ? 0 : 1;
}
