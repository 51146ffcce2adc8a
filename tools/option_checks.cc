#include "tools/option_checks.h"

#include <sched.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <thread>

namespace evortho::tools {
namespace {

std::string Num(double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

// Parses the whole token as a double; false for text or trailing garbage.
bool ParseNumber(const std::string& s, double* v) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0';
}

}  // namespace

CLI::Validator FiniteRange(double lo, double hi, const std::string& unit, bool lo_open) {
  const std::string range =
      (lo_open ? "(" : "[") + Num(lo) + ", " + Num(hi) + "]" + (unit.empty() ? "" : " " + unit);
  return CLI::Validator(
      [=](std::string& s) -> std::string {
        double v = 0;
        if (!ParseNumber(s, &v)) return "must be a number in " + range + ", got '" + s + "'";
        if (!std::isfinite(v) || errno == ERANGE)
          return "must be a finite number in " + range + ", got '" + s + "'";
        if (v < lo || v > hi || (lo_open && v == lo)) return "must be in " + range + ", got " + s;
        return "";
      },
      "in " + range);
}

CLI::Validator MultipleInRange(int step, int lo, int hi) {
  const std::string range = "a multiple of " + std::to_string(step) + " in [" + std::to_string(lo) +
                            ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [=](std::string& s) -> std::string {
        double v = 0;
        if (!ParseNumber(s, &v) || !std::isfinite(v) || v != std::floor(v) || v < lo || v > hi ||
            static_cast<long long>(v) % step != 0)
          return "must be " + range + ", got '" + s + "'";
        return "";
      },
      range);
}

int EffectiveThreads(int requested, std::string* warning) {
  // The cores this process may run on (taskset / cgroup affinity).
  cpu_set_t set;
  int cores = 0;
  if (sched_getaffinity(0, sizeof(set), &set) == 0) cores = CPU_COUNT(&set);
  if (cores <= 0) cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  if (requested <= 0) return cores;
  if (requested > cores) {
    *warning = "--threads " + std::to_string(requested) + " exceeds the " + std::to_string(cores) +
               " cores of this machine: using " + std::to_string(cores) +
               " (more threads only add memory: per-thread buffers)";
    return cores;
  }
  return requested;
}

}  // namespace evortho::tools
