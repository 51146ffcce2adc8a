#include "io/event_stats.h"

#include <algorithm>
#include <filesystem>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"

namespace evortho {

double EventStats::EventRate() const {
  const double d = DurationS();
  return d > 0 ? num_events / d : 0;
}

double EventStats::TriggerRate() const {
  const int64_t n =
      num_rising_triggers > 0 ? num_rising_triggers : num_triggers - num_rising_triggers;
  const double d = (t_last_trigger_us - t_first_trigger_us) * 1e-6;
  return n > 1 && d > 0 ? (n - 1) / d : 0;
}

bool EventStatsOptions::Check(std::string* error) const {
  if (initial_window_us < 1 || max_events_per_window < 1000) {
    if (error) *error = "initial_window_us must be >= 1, max_events_per_window >= 1000";
    return false;
  }
  return true;
}

EventStats ComputeEventStats(const std::string& path, const EventStatsOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw Error("invalid inspect options: " + error);
  const std::string resolved = ResolveEventRecording(path);
  auto reader = OpenEventReader(resolved);
  return ComputeEventStats(*reader, resolved, options);
}

EventStats ComputeEventStats(EventReader& reader_ref, const std::string& name,
                             const EventStatsOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw Error("invalid inspect options: " + error);
  EventReader* reader = &reader_ref;
  Timer timer;
  EventStats s;
  s.path = name;
  s.info = reader->Info();
  const std::vector<Trigger> triggers = reader->Triggers();
  s.num_triggers = static_cast<int64_t>(triggers.size());
  int64_t first_edge = 0, last_edge = 0;
  bool have_edge = false;
  for (const Trigger& t : triggers) {
    if (t.value) ++s.num_rising_triggers;
  }
  // Rate from the edge kind that is present (rising when any).
  const int8_t kind = s.num_rising_triggers > 0 ? 1 : 0;
  for (const Trigger& t : triggers) {
    if (t.value != kind) continue;
    if (!have_edge) first_edge = t.t_us;
    last_edge = t.t_us;
    have_edge = true;
  }
  s.t_first_trigger_us = first_edge;
  s.t_last_trigger_us = last_edge;

  const int64_t t_begin = s.info.t_first_us;
  const int64_t t_end = s.info.t_last_us + 1;
  ProgressCounter progress("inspect", std::max<int64_t>(1, (t_end - t_begin) / 1000));
  std::vector<Event> window;
  int64_t w = options.initial_window_us;
  int64_t t_min = INT64_MAX, t_max = INT64_MIN;
  for (int64_t t0 = t_begin; t0 < t_end;) {
    const int64_t t1 = std::min(t_end, t0 + w);
    window.clear();
    reader->ReadWindow(t0, t1, &window);
    for (const Event& e : window) {
      s.num_on += e.p;
      s.max_x = std::max<int>(s.max_x, e.x);
      s.max_y = std::max<int>(s.max_y, e.y);
    }
    if (!window.empty()) {
      t_min = std::min(t_min, window.front().t_us);
      t_max = std::max(t_max, window.back().t_us);
    }
    s.num_events += static_cast<int64_t>(window.size());
    progress.Step((t1 - t0) / 1000);
    ThrowIfCancelled();
    t0 = t1;
    const int64_t n = static_cast<int64_t>(window.size());
    if (n > options.max_events_per_window && w > 1)
      w = std::max<int64_t>(1, w / 2);
    else if (n < options.max_events_per_window / 8 && w < 10'000'000)
      w *= 2;
  }
  progress.Finish();
  if (s.num_events > 0) {
    s.t_first_us = t_min;
    s.t_last_us = t_max;
  }
  s.defects = reader->Defects();
  if (s.defects.Total() > 0)
    LogWarning("inspect", s.path + ": " + s.defects.Describe(s.info.geometry) + " (dropped)");
  if (s.info.num_events >= 0 && s.info.num_events != s.num_events + s.defects.Total())
    throw Error(Str() << "the file declares " << s.info.num_events << " events but " << s.num_events
                      << " lie in its time range (unsorted or corrupt)",
                s.path);
  s.seconds = timer.ElapsedSeconds();
  LogInfo("inspect", Str() << s.path << ": " << s.num_events << " events, " << s.num_triggers
                           << " triggers in " << s.seconds << " s");
  return s;
}

SensorCsvStats SummarizeSensorCsv(const std::string& path, const std::string& name) {
  const CsvTable table = CsvTable::Read(path);
  SensorCsvStats s;
  s.path = path;
  s.name = name;
  s.columns = table.header();
  const int ct = table.Column("t");
  s.rows = static_cast<int64_t>(table.NumRows());
  double prev = 0;
  for (size_t r = 0; r < table.NumRows(); ++r) {
    const double t = table.GetDouble(r, ct);
    if (r == 0) {
      s.t_first_s = s.t_last_s = t;
    } else {
      if (t <= prev) ++s.non_increasing;
      s.t_first_s = std::min(s.t_first_s, t);
      s.t_last_s = std::max(s.t_last_s, t);
    }
    prev = t;
  }
  return s;
}

std::vector<std::pair<std::string, std::string>> SequenceSensorCsvs(const std::string& seq_dir) {
  namespace fs = std::filesystem;
  std::vector<std::pair<std::string, std::string>> out;
  std::error_code ec;
  for (const char* n : {"imu", "gnss", "range", "rgb/frames"}) {
    const fs::path p = fs::path(seq_dir) / (std::string(n) + ".csv");
    if (fs::is_regular_file(p, ec)) out.emplace_back(n, p.string());
  }
  const fs::path sync = fs::path(seq_dir) / "sync";
  if (fs::is_directory(sync, ec)) {
    std::vector<std::pair<std::string, std::string>> s;
    for (const auto& entry : fs::directory_iterator(sync, ec)) {
      if (entry.is_regular_file() && entry.path().extension() == ".csv")
        s.emplace_back("sync/" + entry.path().stem().string(), entry.path().string());
    }
    std::sort(s.begin(), s.end());
    out.insert(out.end(), s.begin(), s.end());
  }
  return out;
}

}  // namespace evortho
