// Simulate step: the sensor clocks and the sync pulses they recorded
// (sim/simulate_internal.h).
#include <cstdio>
#include <random>

#include "events/sync.h"
#include "sim/simulate_internal.h"

namespace evortho::sim_internal {

std::vector<SimClock> SimulateClocks(const SimulatorOptions& o) {
  std::vector<SimClock> clocks;
  std::mt19937_64 rng(o.seed * 4099 + 1);
  std::uniform_real_distribution<double> off(-3, 3), drift(-40, 40);
  // The event camera's clock is the synchronised clock (the reference of
  // `evortho sync`), so a synchronised copy lands on the clock of the main
  // files; the other sensors have their own offset, drift and jitter.
  for (const char* s : {"events", "rgb", "imu"}) {
    SimClock c;
    c.sensor = s;
    const bool reference = std::string(s) == "events";
    c.offset_s = reference ? 0.0 : off(rng);
    c.drift_ppm = reference ? 0.0 : drift(rng);
    c.jitter_s = reference ? 1e-6 : (std::string(s) == "imu" ? 5e-5 : 2e-5);
    clocks.push_back(c);
  }
  return clocks;
}

void WriteSyncFiles(const SimulatorOptions& o, const std::vector<SimSyncRecord>& sync,
                    const std::string& out_dir) {
  for (const SimSyncRecord& rec : sync) {
    AtomicText f(out_dir + "/sync/" + rec.clock.sensor + ".csv");
    f.out() << "t\n";
    char buf[64];
    for (double t : rec.local_t_s) {
      std::snprintf(buf, sizeof(buf), "%.7f\n", t);
      f.out() << buf;
    }
    f.Commit();
  }
  {
    AtomicText f(out_dir + "/truth/clocks.yaml");
    f.out() << "# local_t = offset_s + (1 + drift_ppm * 1e-6) * t + N(0, jitter_s)\n"
            << "# t = the synchronised clock of events.h5 and the CSVs (seconds)\n"
            << "sync:\n  period_s: " << o.sync.period_s << "\n  anchor_t_s: " << o.sync.start_s
            << "\n  gap_pattern: [";
    const std::vector<int>& pat =
        o.sync.gap_pattern.empty() ? kDefaultSyncGapPattern : o.sync.gap_pattern;
    for (size_t i = 0; i < pat.size(); ++i) f.out() << (i ? ", " : "") << pat[i];
    f.out() << "]\nsensors:\n";
    for (const SimSyncRecord& rec : sync) {
      char buf[512];
      std::snprintf(buf, sizeof(buf),
                    "  %s:\n    offset_s: %.9f\n    drift_ppm: %.6f\n    jitter_s: %.3g\n"
                    "    lost_probability: %.4g\n    pulses_emitted: %lld\n"
                    "    pulses_recorded: %zu\n",
                    rec.clock.sensor.c_str(), rec.clock.offset_s, rec.clock.drift_ppm,
                    rec.clock.jitter_s, rec.clock.lost_probability,
                    static_cast<long long>(rec.emitted), rec.local_t_s.size());
      f.out() << buf;
    }
    f.Commit();
  }
}

}  // namespace evortho::sim_internal
