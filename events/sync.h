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
#include <map>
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

struct SyncOptions {
  // Silence pattern of the start of the train (see the top of this file).
  std::vector<int> gap_pattern = kDefaultSyncGapPattern;
  // Nominal pulse period on every clock, seconds.
  double period_s = kDefaultSyncPeriodS;
  // Sensor whose clock becomes the common clock. "events" = the event
  // camera: its EXT_TRIGGER events when the recording has any, else
  // SEQ/sync/events.csv.
  std::string reference = "events";
  // A pulse belongs to a slot when its distance to the predicted time is
  // within this fraction of the period (jitter tolerance).
  double slot_tolerance = 0.25;
  // Robust fit: residuals beyond outlier_sigma * 1.4826 * MAD (and at least
  // min_outlier_threshold_s) are rejected, and the fit repeated.
  double outlier_sigma = 4.0;
  double min_outlier_threshold_s = 2e-6;
  // Fewer matched pulses than this for a sensor is an error.
  int min_matched_pulses = 10;
  // Event-camera triggers: edge used (1 rising, 0 falling, -1 either) and
  // channel (-1 any).
  int trigger_edge = 1;
  int trigger_id = -1;

  bool Check(std::string* error) const;
};

// Slot number of each pulse of one sensor (-1: not on the train, e.g. a
// spurious pulse). Throws evortho::Error naming `source` when the start
// pattern is not found.
struct PulseSlots {
  std::vector<int64_t> slot;
  int64_t anchor_index = -1;  // pulse at slot 0, -1 when the anchor was lost
  int64_t num_assigned = 0;
  int64_t num_unassigned = 0;
};
PulseSlots AssignPulseSlots(const std::vector<double>& t_local_s, const SyncOptions& options,
                            const std::string& source);

// Clock of one sensor against the reference:
//   t_reference = (1 + drift_ppm * 1e-6) * t_local + offset_s.
struct ClockModel {
  std::string sensor;
  std::string source;  // file the pulses came from
  double offset_s = 0;
  double drift_ppm = 0;
  int64_t pulses = 0;    // recorded pulses
  int64_t matched = 0;   // pulses sharing a slot with the reference
  int64_t rejected = 0;  // matched pulses rejected as outliers
  double residual_rms_s = 0;
  double residual_max_s = 0;
  double ToReference(double t_local_s) const {
    return (1 + drift_ppm * 1e-6) * t_local_s + offset_s;
  }
};

// Robust line fit of t_ref against t_local (equal lengths, >= 2 pairs).
ClockModel FitClock(const std::vector<double>& t_local_s, const std::vector<double>& t_ref_s,
                    const SyncOptions& options);

// Pulse trains of every sensor (local seconds) -> one clock per sensor
// against `options.reference` (its own model is the identity).
std::vector<ClockModel> SynchroniseClocks(
    const std::map<std::string, std::vector<double>>& pulses_s,
    const std::map<std::string, std::string>& sources, const SyncOptions& options);

struct SyncSummary {
  std::string reference;
  std::vector<ClockModel> clocks;
  std::string clocks_path;  // SEQ/sync/clocks.yaml
  std::string applied_dir;  // synchronised copy, empty when not asked
  std::vector<std::string> applied_files;
  double seconds = 0;
  std::string BriefReport() const;
};

// `evortho sync SEQ`: reads SEQ/sync/<sensor>.csv (column t) and the event
// recording's triggers, fits the clocks and writes SEQ/sync/clocks.yaml.
// With apply_dir, also writes a synchronised sequence there: imu.csv,
// gnss.csv, range.csv and rgb/frames.csv with t mapped to the reference
// clock (sensor names imu, gnss, range, rgb), everything else symlinked.
SyncSummary SyncSequence(const SyncOptions& options, const std::string& seq_dir,
                         const std::string& apply_dir = "");

// clocks.yaml text for a set of clocks.
std::string ClocksYaml(const SyncSummary& summary, const SyncOptions& options);

}  // namespace evortho
