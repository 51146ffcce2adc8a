// Summaries of recordings for `evortho inspect`: an event stream (streamed,
// never loaded whole) and the time-stamped sensor CSVs of a sequence folder.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "io/event_reader.h"

namespace evortho {

struct EventStats {
  std::string path;
  EventStreamInfo info;
  int64_t num_events = 0;
  int64_t num_on = 0;
  int64_t t_first_us = 0;
  int64_t t_last_us = 0;
  int max_x = -1;  // largest coordinates seen (-1 without events)
  int max_y = -1;
  EventDefects defects;  // invalid events the reader dropped (not in num_events)
  int64_t num_triggers = 0;
  int64_t num_rising_triggers = 0;
  int64_t t_first_trigger_us = 0;
  int64_t t_last_trigger_us = 0;
  double seconds = 0;  // time taken to compute

  double DurationS() const { return (t_last_us - t_first_us) * 1e-6; }
  // Events per second over the time range (0 for < 2 distinct times).
  double EventRate() const;
  // Rising trigger edges per second (falling edges when there are none).
  double TriggerRate() const;
  double OnFraction() const { return num_events > 0 ? double(num_on) / double(num_events) : 0; }
};

struct EventStatsOptions {
  // First streaming window, microseconds; adapted to keep windows at a few
  // million events at most.
  int64_t initial_window_us = 10'000;
  // Upper bound on events per window before the window shrinks.
  int64_t max_events_per_window = 2'000'000;
  bool Check(std::string* error) const;
};

// Streams every event of the recording once. Throws evortho::Error for
// corrupt input (from the reader).
EventStats ComputeEventStats(const std::string& path, const EventStatsOptions& options = {});
// The same over an open reader (e.g. the event topic of a bag); `name`
// becomes EventStats::path.
EventStats ComputeEventStats(EventReader& reader, const std::string& name,
                             const EventStatsOptions& options = {});

struct SensorCsvStats {
  std::string path;
  std::string name;  // e.g. "imu", "gnss", "rgb/frames", "sync/rgb"
  std::vector<std::string> columns;
  int64_t rows = 0;
  double t_first_s = 0;
  double t_last_s = 0;
  int64_t non_increasing = 0;  // rows whose t is <= the previous row's
  double RateHz() const {
    return rows > 1 && t_last_s > t_first_s ? (rows - 1) / (t_last_s - t_first_s) : 0;
  }
};

// Reads a CSV with a numeric column `t` (seconds). Throws evortho::Error
// naming the file, line and column when it is missing, ragged or not numeric.
SensorCsvStats SummarizeSensorCsv(const std::string& path, const std::string& name);

// The sensor CSVs present in a sequence folder, in a fixed order: imu.csv,
// gnss.csv, range.csv, rgb/frames.csv, then sync/*.csv (sorted).
std::vector<std::pair<std::string, std::string>> SequenceSensorCsvs(const std::string& seq_dir);

}  // namespace evortho
