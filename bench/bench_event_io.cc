// Event I/O throughput on one core: EVT3 / EVT2 decoding and HDF5 (M3ED
// layout) streaming, each against a plain memcpy of the same bytes (the
// ceiling). Synthetic stream: sorted events at ~10 Mev/s, half of them in
// row runs that EVT3 vectorises (as sensors emit them), half isolated.
//
//   bench_event_io [num_events=10000000] [work_dir=/tmp] [all|evt3|h5]
// Times are thread CPU seconds (best of a few runs).
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "core/logging.h"
#include "io/event_raw.h"
#include "io/event_reader.h"
#include "io/events_h5.h"

using namespace evortho;

namespace {

// Thread CPU time (user + system): on a shared machine wall time also counts
// the time spent waiting for a core, which is not the decoder's speed.
double Now() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

template <typename F>
double BestOf(int reps, F&& f) {
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const double t0 = Now();
    f();
    best = std::min(best, Now() - t0);
  }
  return best;
}

std::vector<Event> MakeStream(int64_t n) {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> ux(0, 1279 - 24), uy(0, 719), up(0, 1), ulen(2, 12),
      ugap(0, 2);
  std::vector<Event> ev;
  ev.reserve(n);
  int64_t t = 0;
  while (static_cast<int64_t>(ev.size()) < n) {
    t += 1;  // ~10 events per microsecond on average below
    for (int k = 0; k < 2 && static_cast<int64_t>(ev.size()) < n; ++k) {
      const int y = uy(rng), p = up(rng);
      if (k == 0) {
        int x = ux(rng);
        const int len = ulen(rng);
        for (int i = 0; i < len && static_cast<int64_t>(ev.size()) < n; ++i) {
          ev.push_back(
              {t, static_cast<uint16_t>(x), static_cast<uint16_t>(y), static_cast<int8_t>(p)});
          x += 1 + (ugap(rng) == 0);
        }
      } else {
        for (int i = 0; i < 4 && static_cast<int64_t>(ev.size()) < n; ++i)
          ev.push_back({t, static_cast<uint16_t>(ux(rng)), static_cast<uint16_t>(uy(rng)),
                        static_cast<int8_t>(up(rng))});
      }
    }
  }
  return ev;
}

void Row(const char* name, int64_t n, double seconds, double ceiling_seconds) {
  std::printf("%-42s %9.1f Mev/s  (%.3f s, %5.1f %% of memcpy ceiling %.1f Mev/s)\n", name,
              n / seconds / 1e6, seconds, 100 * ceiling_seconds / seconds,
              n / ceiling_seconds / 1e6);
}

int64_t StreamReader(EventReader* reader, int64_t window_us) {
  const EventStreamInfo info = reader->Info();
  std::vector<Event> w;
  int64_t count = 0;
  for (int64_t t0 = info.t_first_us; t0 <= info.t_last_us; t0 += window_us) {
    w.clear();
    reader->ReadWindow(t0, t0 + window_us, &w);
    count += static_cast<int64_t>(w.size());
  }
  return count;
}

}  // namespace

int main(int argc, char** argv) {
  const int64_t n = argc > 1 ? std::atoll(argv[1]) : 10'000'000;
  const std::string work = argc > 2 ? argv[2] : "/tmp";
  const std::string only = argc > 3 ? argv[3] : "all";
  SetSink(std::make_shared<StderrSink>(LogLevel::kWarning));
  const std::string dir = work + "/evortho_bench_event_io_" + std::to_string(::getpid());
  std::filesystem::create_directories(dir);

  std::printf("bench_event_io: %lld synthetic events (one core)\n", static_cast<long long>(n));
  const std::vector<Event> events = MakeStream(n);
  std::printf("stream: %.3f s of events, %.1f Mev/s event rate\n", events.back().t_us * 1e-6,
              n / (events.back().t_us * 1e-6) / 1e6);

  if (only == "all" || only == "evt3") {
    // --- EVT3 decode (in memory, blocks of 4096 words like the file reader)
    // ---
    const std::vector<uint16_t> evt3 = EncodeEvt3(events, {}, true);
    std::printf("EVT3: %zu words, %.2f bytes/event\n", evt3.size(), 2.0 * evt3.size() / n);
    std::vector<uint16_t> copy(evt3.size());
    const double t_memcpy3 =
        BestOf(5, [&] { std::memcpy(copy.data(), evt3.data(), evt3.size() * 2); });
    std::vector<Event> scratch(4096 * Evt3Decoder::kMaxEventsPerWord);
    int64_t decoded = 0;
    const double t_evt3 = BestOf(3, [&] {
      Evt3Decoder d;
      decoded = 0;
      for (size_t i = 0; i < evt3.size(); i += 4096) {
        const size_t m = std::min<size_t>(4096, evt3.size() - i);
        decoded += d.Decode(evt3.data() + i, m, scratch.data(), nullptr);
      }
    });
    if (decoded != n) {
      std::fprintf(stderr, "EVT3 decode count mismatch: %lld\n", static_cast<long long>(decoded));
      return 1;
    }
    // Output-side ceiling too: writing 16-byte events is what decode must do.
    std::vector<Event> out_copy(events.size());
    const double t_memcpy_events = BestOf(
        3, [&] { std::memcpy(out_copy.data(), events.data(), events.size() * sizeof(Event)); });
    Row("EVT3 decode (memory, 4096-word blocks)", n, t_evt3, t_memcpy3);
    std::printf("%-42s %9.1f Mev/s  (memcpy of the decoded 16-byte events)\n",
                "  output-size memcpy", n / t_memcpy_events / 1e6);

    // --- EVT3 file reader, 10 ms windows (page cache warm) ---
    const std::string raw3 = dir + "/events.raw";
    RawWriterOptions ro;
    ro.geometry = {1280, 720};
    WriteEvt3(raw3, events, {}, ro);
    const double t_file3 = BestOf(2, [&] {
      auto r = OpenEventReader(raw3);
      r->Info();  // full scan done once per reader: time it separately below
      decoded = StreamReader(r.get(), 10'000);
    });
    const double t_scan3 = BestOf(2, [&] { OpenEventReader(raw3)->Info(); });
    Row("EVT3 file: Info() scan", n, t_scan3, t_memcpy3);
    Row("EVT3 file: scan + 10 ms windows", n, t_file3, t_memcpy3);

    // --- EVT2 decode ---
    const std::string raw2 = dir + "/events2.raw";
    WriteEvt2(raw2, events, {}, ro);
    const double t_scan2 = BestOf(2, [&] { OpenEventReader(raw2)->Info(); });
    const double t_memcpy2 = t_memcpy3 * 4.0 * n / (2.0 * evt3.size());  // 4 B/event
    Row("EVT2 file: Info() scan", n, t_scan2, t_memcpy2);
  }
  if (only == "all" || only == "h5") {
    const char* wenv = std::getenv("EVIO_BENCH_WINDOW_US");
    const int64_t window_us = wenv ? std::atoll(wenv) : 10'000;

    // --- HDF5 streaming: gzip-1 + shuffle (default) and uncompressed ---
    for (int level : {1, 0}) {
      const std::string h5 = dir + "/events" + std::to_string(level) + ".h5";
      EventsH5WriterOptions wo;
      wo.gzip_level = level;
      const double t_write = BestOf(1, [&] { WriteEventsH5(h5, events, {1280, 720}, wo); });
      const double mb = std::filesystem::file_size(h5) / 1e6;
      // Ceiling: memcpy of the column bytes (2 + 2 + 8 + 1 = 13 per event).
      std::vector<char> src(13 * n), dst(13 * n);
      std::memset(src.data(), 1, src.size());
      const double t_ceiling = BestOf(3, [&] { std::memcpy(dst.data(), src.data(), src.size()); });
      int64_t count = 0;
      const double t_read = BestOf(2, [&] {
        auto r = OpenEventReader(h5);
        count = StreamReader(r.get(), window_us);
      });
      if (count != n) {
        std::fprintf(stderr, "HDF5 count mismatch: %lld\n", static_cast<long long>(count));
        return 1;
      }
      char name[96];
      std::snprintf(name, sizeof(name), "HDF5 %s: 10 ms windows",
                    level ? "gzip-1+shuffle" : "uncompressed");
      Row(name, n, t_read, t_ceiling);
      std::printf("%-42s %9.1f Mev/s  (file %.1f MB, %.2f bytes/event)\n",
                  level ? "  write gzip-1+shuffle" : "  write uncompressed", n / t_write / 1e6, mb,
                  mb * 1e6 / n);
    }
  }
  std::error_code ec;
  if (!std::getenv("EVIO_BENCH_KEEP")) std::filesystem::remove_all(dir, ec);
  return 0;
}
