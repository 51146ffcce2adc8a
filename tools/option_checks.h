// CLI11 checks for numeric options. CLI::Range and CLI::PositiveNumber let
// NaN through (every comparison with NaN is false) and CLI11 parses "nan"
// and "inf" as doubles, so every numeric option uses these instead: finite,
// in range, and the range in the message.
#pragma once

#include <string>

#include <CLI/CLI.hpp>

namespace evortho::tools {

// A finite number in [lo, hi] (or (lo, hi] with lo_open). `unit` (e.g. "m")
// is appended to the range in the message.
CLI::Validator FiniteRange(double lo, double hi, const std::string& unit = "",
                           bool lo_open = false);
// An integer multiple of `step` in [lo, hi].
CLI::Validator MultipleInRange(int step, int lo, int hi);

// Threads to use for --threads N: 0 = all cores; more than the cores is
// capped to the core count with a warning (more threads only add memory).
int EffectiveThreads(int requested, std::string* warning);

}  // namespace evortho::tools
