// Speed of the learned reconstruction (events/reconstruction.h, --method
// learned) on one core: thread CPU time per recurrent step (25 ms of events,
// one cv::dnn forward) at a given sensor size, fed a moving-edge stream at
// 2 M ev/s. Reports steps/s and the equivalent 5 ms windows per second (how
// much event time one core reconstructs per second, in the unit).
// Usage: bench_learned [width=640] [height=360] [steps=20]
#include <time.h>

#include <cstdio>
#include <cstdlib>
#include <random>
#include <vector>

#include <opencv2/core.hpp>

#include "events/reconstruction.h"

using namespace evortho;

int main(int argc, char** argv) {
  const int w = argc > 1 ? std::atoi(argv[1]) : 640;
  const int h = argc > 2 ? std::atoi(argv[2]) : 360;
  const int steps = argc > 3 ? std::atoi(argv[3]) : 20;
  cv::setNumThreads(1);
  ReconstructionOptions o;
  o.method = "learned";
  const OnnxModelSpec spec = LearnedModelSpec();
  auto r = MakeReconstructor(o, w, h);
  const int64_t step_us = static_cast<int64_t>(spec.step_s * 1e6);
  const int64_t rate_per_us = 2;  // 2 M ev/s
  std::mt19937 rng(3);
  auto cpu = [] {
    timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
  };
  double best = 1e9, total = 0;
  for (int k = 0; k < steps; ++k) {
    std::vector<Event> ev(static_cast<size_t>(step_us * rate_per_us));
    for (size_t i = 0; i < ev.size(); ++i) {
      ev[i].t_us = k * step_us + static_cast<int64_t>(i) / rate_per_us;
      const int col = static_cast<int>((ev[i].t_us / 2000) % w);  // 500 px/s
      ev[i].x = static_cast<uint16_t>((col + rng() % 4) % w);
      ev[i].y = static_cast<uint16_t>(rng() % h);
      ev[i].p = (rng() & 3) != 0;
    }
    const double t0 = cpu();
    r->AddEvents(ev.data(), ev.size());
    r->Render((k + 1) * step_us);
    const double dt = cpu() - t0;
    if (k > 0) total += dt;  // the first step allocates
    best = std::min(best, dt);
  }
  const double mean = total / std::max(1, steps - 1);
  std::printf(
      "learned %dx%d: %.1f ms/step mean, %.1f best (thread CPU); %.1f steps/s = %.0f "
      "five-ms windows/s of event time\n",
      w, h, 1e3 * mean, 1e3 * best, 1 / mean, spec.step_s / 0.005 / mean);
  return 0;
}
