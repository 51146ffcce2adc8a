// Clock synchronisation from hardware sync pulses (`evortho sync`).
//
// The rig's sync board emits a pulse train (50 Hz by default) that starts
// with a pattern of silences: after the first pulse (the anchor, slot 0),
// gap_pattern[0] pulses are left out, then one pulse, then gap_pattern[1]
// pulses are left out, and so on; after the last gap the train is regular.
// Slot k of the train is emitted at t_anchor + k * period on the board's
// clock. With the default pattern {3, 5, 2} the present slots are
//   0, 4, 10, 13, 14, 15, 16, ...
// Every sensor records the pulses it receives on its own clock
// (SEQ/sync/<sensor>.csv, column t in seconds; the event camera records them
// as EXT_TRIGGER events). Finding the pattern gives each recorded pulse its
// slot number, which matches pulses one to one across sensors even when some
// are lost; a robust line fit of reference time against local time then gives
// each sensor's offset and drift (EvMAPPER, Cladera et al.: "a start pattern
// of predefined silence gaps marks the first pulse unambiguously").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace evortho {

// Default silence pattern: numbers of missing pulses after the anchor pulse
// and after each following pattern pulse. Shared with the simulator.
inline const std::vector<int> kDefaultSyncGapPattern = {3, 5, 2};

// Default pulse period of the sync train, seconds (50 Hz).
inline constexpr double kDefaultSyncPeriodS = 0.02;

// Slot numbers of the pulses the board emits: the pattern pulses, the last of
// which starts the regular train of `num_regular` consecutive slots (counting
// that last pattern pulse). E.g. {3,5,2}, 3 -> {0, 4, 10, 13, 14, 15}.
inline std::vector<int64_t> SyncPulseSlots(const std::vector<int>& gap_pattern,
                                           int64_t num_regular) {
  std::vector<int64_t> slots;
  int64_t k = 0;
  slots.push_back(k);
  for (int gap : gap_pattern) {
    k += gap + 1;
    slots.push_back(k);
  }
  for (int64_t i = 1; i < num_regular; ++i) slots.push_back(k + i);
  return slots;
}

}  // namespace evortho
