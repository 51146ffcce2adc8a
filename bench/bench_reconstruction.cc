// Throughput of event-frame reconstruction (events/reconstruction.h), one
// core: M events/s for hpf, count and cf on a 1280x720 sensor (IMX636), for
// two synthetic streams: uniformly random pixels (worst case for caches) and
// a sweeping edge (neighbouring events, like a real flight).
// Times are thread CPU time (CLOCK_THREAD_CPUTIME_ID), so that a loaded
// shared machine does not count other processes' time slices.
// Usage: bench_reconstruction [million_events=20]
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include "events/reconstruction.h"

using namespace evortho;

namespace {

std::vector<Event> RandomStream(size_t n, int w, int h) {
  std::mt19937 rng(1);
  std::vector<Event> ev(n);
  for (size_t i = 0; i < n; ++i) {
    ev[i].t_us = static_cast<int64_t>(i / 20);  // 20 M ev/s
    ev[i].x = rng() % w;
    ev[i].y = rng() % h;
    ev[i].p = rng() & 1;
  }
  return ev;
}

std::vector<Event> EdgeStream(size_t n, int w, int h) {
  std::mt19937 rng(2);
  std::vector<Event> ev(n);
  for (size_t i = 0; i < n; ++i) {
    // A vertical edge moving right, events along it in row order.
    const size_t col = (i / h) % w;
    ev[i].t_us = static_cast<int64_t>(i / 20);
    ev[i].x = static_cast<uint16_t>((col + (rng() % 3)) % w);
    ev[i].y = static_cast<uint16_t>(i % h);
    ev[i].p = (i / (h * 40)) & 1;
  }
  return ev;
}

double Run(const std::string& method, const std::vector<Event>& ev, int w, int h) {
  ReconstructionOptions o;
  o.method = method;
  auto r = MakeReconstructor(o, w, h);
  if (method == "cf") r->AddLogFrame(0, cv::Mat(h, w, CV_32F, cv::Scalar(-1.0f)));
  auto cpu = [] {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
  };
  const double t0 = cpu();
  // Batches of 1 M events as prepare feeds them.
  for (size_t i = 0; i < ev.size(); i += 1000000) {
    r->AddEvents(ev.data() + i, std::min<size_t>(1000000, ev.size() - i));
  }
  const double s = cpu() - t0;
  volatile float sink = r->Render(ev.back().t_us).at<float>(h / 2, w / 2);
  (void)sink;
  return ev.size() / s / 1e6;
}

}  // namespace

int main(int argc, char** argv) {
  const size_t n = static_cast<size_t>((argc > 1 ? std::atof(argv[1]) : 20.0) * 1e6);
  const int w = 1280, h = 720;
  const std::vector<Event> random = RandomStream(n, w, h);
  const std::vector<Event> edge = EdgeStream(n, w, h);
  std::printf("events: %zu, sensor %dx%d, one thread, CPU time\n", n, w, h);
  std::printf("%-6s %14s %14s\n", "method", "random Mev/s", "edge Mev/s");
  for (const char* m : {"hpf", "count", "cf"}) {
    std::printf("%-6s %14.1f %14.1f\n", m, Run(m, random, w, h), Run(m, edge, w, h));
  }
  return 0;
}
