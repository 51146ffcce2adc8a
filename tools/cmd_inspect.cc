// evortho inspect FILE|SEQ: what a user wants to know about a recording
// before processing it (format, geometry, counts, time range, rates).
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "core/error.h"
#include "events/recording.h"
#include "io/event_stats.h"
#include "tools/commands.h"

namespace evortho::tools {
namespace {

struct InspectArgs {
  std::string input;
  bool json = false;
  bool no_events = false;
  RecordingOptions recording;
  std::vector<std::string> topics;  // role=topic
};

nlohmann::json EventsJson(const EventStats& s) {
  nlohmann::json j;
  j["path"] = s.path;
  j["format"] = s.info.format;
  j["width"] = s.info.geometry.width;
  j["height"] = s.info.geometry.height;
  j["events"] = s.num_events;
  j["on_events"] = s.num_on;
  j["off_events"] = s.num_events - s.num_on;
  j["on_fraction"] = s.OnFraction();
  j["t_first_us"] = s.t_first_us;
  j["t_last_us"] = s.t_last_us;
  j["duration_s"] = s.DurationS();
  j["event_rate_per_s"] = s.EventRate();
  j["max_x"] = s.max_x;
  j["max_y"] = s.max_y;
  j["invalid_events"] = {{"outside_sensor", s.defects.outside_sensor},
                         {"bad_polarity", s.defects.bad_polarity}};
  j["triggers"] = s.num_triggers;
  j["rising_triggers"] = s.num_rising_triggers;
  j["trigger_rate_hz"] = s.TriggerRate();
  return j;
}

nlohmann::json CsvJson(const SensorCsvStats& s) {
  nlohmann::json j;
  j["path"] = s.path;
  j["columns"] = s.columns;
  j["rows"] = s.rows;
  j["t_first_s"] = s.t_first_s;
  j["t_last_s"] = s.t_last_s;
  j["duration_s"] = s.t_last_s - s.t_first_s;
  j["rate_hz"] = s.RateHz();
  j["non_increasing_t"] = s.non_increasing;
  return j;
}

std::string Rate(double per_s) {
  char buf[64];
  if (per_s >= 1e6)
    std::snprintf(buf, sizeof(buf), "%.2f Mev/s", per_s / 1e6);
  else if (per_s >= 1e3)
    std::snprintf(buf, sizeof(buf), "%.2f kev/s", per_s / 1e3);
  else
    std::snprintf(buf, sizeof(buf), "%.1f ev/s", per_s);
  return buf;
}

void PrintEvents(const EventStats& s) {
  std::printf("%s\n", s.path.c_str());
  std::printf("  format      %s\n", s.info.format.c_str());
  std::printf("  geometry    %d x %d (largest x, y seen: %d, %d)\n", s.info.geometry.width,
              s.info.geometry.height, s.max_x, s.max_y);
  std::printf("  events      %lld (ON %.1f %%, OFF %.1f %%)\n",
              static_cast<long long>(s.num_events), 100 * s.OnFraction(),
              s.num_events ? 100 * (1 - s.OnFraction()) : 0.0);
  if (s.defects.Total() > 0)
    std::printf("  invalid     %s (dropped)\n", s.defects.Describe(s.info.geometry).c_str());
  std::printf("  time        %.6f .. %.6f s (duration %.6f s)\n", s.t_first_us * 1e-6,
              s.t_last_us * 1e-6, s.DurationS());
  std::printf("  event rate  %s\n", Rate(s.EventRate()).c_str());
  if (s.num_triggers > 0) {
    std::printf("  triggers    %lld (%lld rising), %.3f Hz, %.6f .. %.6f s\n",
                static_cast<long long>(s.num_triggers),
                static_cast<long long>(s.num_rising_triggers), s.TriggerRate(),
                s.t_first_trigger_us * 1e-6, s.t_last_trigger_us * 1e-6);
  } else {
    std::printf("  triggers    none\n");
  }
}

void PrintCsv(const SensorCsvStats& s) {
  std::printf(
      "%-14s %8lld rows, t %.6f .. %.6f s (%.3f s), %.3f Hz%s\n", s.name.c_str(),
      static_cast<long long>(s.rows), s.t_first_s, s.t_last_s, s.t_last_s - s.t_first_s, s.RateHz(),
      s.non_increasing ? (" , " + std::to_string(s.non_increasing) + " non-increasing t").c_str()
                       : "");
}

nlohmann::json DescriptionJson(const RecordingDescription& d) {
  nlohmann::json j;
  j["kind"] = RecordingKindName(d.kind);
  j["path"] = d.path;
  j["files"] = d.files;
  j["calibration"] = d.calibration_source;
  j["notes"] = d.notes;
  nlohmann::json streams = nlohmann::json::array();
  for (const RecordingStream& s : d.streams) {
    streams.push_back({{"name", s.name},
                       {"type", s.type},
                       {"role", s.role},
                       {"messages", s.messages},
                       {"t_first_s", s.t_first_s},
                       {"t_last_s", s.t_last_s},
                       {"supported", s.supported}});
  }
  j["streams"] = streams;
  return j;
}

void PrintDescription(const RecordingDescription& d) {
  std::printf("%s: %s\n", d.path.c_str(), RecordingKindName(d.kind));
  for (const std::string& f : d.files) std::printf("  file        %s\n", f.c_str());
  std::printf("  calibration %s\n", d.calibration_source.empty()
                                        ? "(none: give --calib camchain.yaml)"
                                        : d.calibration_source.c_str());
  for (const RecordingStream& s : d.streams) {
    const double span = s.t_last_s - s.t_first_s;
    std::printf("  %-28s %-40s %-8s %9lld msgs  %.3f s  %.2f Hz%s\n", s.name.c_str(),
                s.type.c_str(), s.role.empty() ? "-" : s.role.c_str(),
                static_cast<long long>(s.messages), span,
                s.messages > 1 && span > 0 ? (s.messages - 1) / span : 0.0,
                s.supported ? "" : "  (unknown type: skipped)");
  }
  for (const std::string& n : d.notes) std::printf("  note        %s\n", n.c_str());
}

// Bags and M3ED files: every stream, then the event stream's statistics.
int RunInspectRecording(const InspectArgs& a) {
  RecordingOptions ro = a.recording;
  for (const std::string& t : a.topics) {
    const size_t eq = t.find('=');
    if (eq == std::string::npos) throw Error("--topic wants ROLE=TOPIC, got '" + t + "'");
    ro.topics[t.substr(0, eq)] = t.substr(eq + 1);
  }
  const std::unique_ptr<Recording> rec = OpenRecording(a.input, ro);
  const RecordingDescription d = rec->Describe();
  nlohmann::json out;
  out["recording"] = DescriptionJson(d);
  EventStats events;
  const bool have_events = !a.no_events;
  if (have_events) {
    std::unique_ptr<EventReader> reader = rec->OpenEvents();
    events = ComputeEventStats(*reader, a.input);
    out["events"] = EventsJson(events);
  }
  if (a.json) {
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  PrintDescription(d);
  if (have_events) PrintEvents(events);
  return 0;
}

// Bags and whole M3ED files; event files (RAW, DAT, events-only HDF5) and
// sequence folders keep the event-file view below.
bool IsRecordingContainer(const std::string& path) {
  RecordingKind kind;
  try {
    kind = DetectRecordingKind(path);
  } catch (const Error&) {
    return false;  // not a container: the event-file path names the problem
  }
  if (kind == RecordingKind::kMcap || kind == RecordingKind::kRosBagFolder) return true;
  return kind == RecordingKind::kM3edHdf5 && IsM3edRecordingFile(path);
}

int RunInspect(const InspectArgs& a) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(a.input, ec)) throw Error("no such file or folder", a.input);
  if (IsRecordingContainer(a.input)) return RunInspectRecording(a);
  const bool is_seq = fs::is_directory(a.input, ec);
  nlohmann::json out;
  bool have_events = false;
  EventStats events;
  if (!a.no_events) {
    bool has_recording = true;
    if (is_seq) {
      try {
        ResolveEventRecording(a.input);
      } catch (const Error&) {
        has_recording = false;
      }
    }
    if (has_recording) {
      events = ComputeEventStats(a.input);
      have_events = true;
    }
  }
  std::vector<SensorCsvStats> sensors;
  if (is_seq) {
    for (const auto& [name, path] : SequenceSensorCsvs(a.input))
      sensors.push_back(SummarizeSensorCsv(path, name));
    if (!have_events && sensors.empty())
      throw Error("no event recording and no sensor CSVs in this folder", a.input);
  }
  if (a.json) {
    if (have_events) out["events"] = EventsJson(events);
    if (is_seq) {
      out["sequence"] = a.input;
      nlohmann::json js = nlohmann::json::object();
      for (const auto& s : sensors) js[s.name] = CsvJson(s);
      out["sensors"] = js;
    }
    std::printf("%s\n", out.dump(2).c_str());
    return 0;
  }
  if (have_events) PrintEvents(events);
  if (is_seq) {
    if (!have_events) std::printf("%s: no event recording\n", a.input.c_str());
    for (const auto& s : sensors) PrintCsv(s);
  }
  return 0;
}

}  // namespace

Command AddInspectCommand(CLI::App& parent) {
  auto args = std::make_shared<InspectArgs>();
  Command cmd;
  cmd.app =
      parent.add_subcommand("inspect",
                            "describe a recording: ROS 2 bag (.mcap or bag folder), M3ED HDF5, "
                            "event file (HDF5, EVT3/EVT2 raw, DAT) or sequence folder");
  CLI::App* app = cmd.app;
  app->add_option(
         "input", args->input,
         "bag (.mcap, or folder with metadata.yaml), M3ED .h5, event file, or sequence folder")
      ->required();
  app->add_option("--topic", args->topics,
                  "bag topic per role, ROLE=TOPIC (roles: events, rgb, imu, gnss, range, trigger)");
  app->add_option("--calib", args->recording.calib_path,
                  "Kalibr camchain to show as the calibration (bags hold none)");
  app->add_flag("--no-sync{false}", args->recording.sync,
                "bags: do not align clocks from the trigger pulses");
  app->add_flag("--json", args->json, "print JSON instead of text");
  app->add_flag("--no-events", args->no_events, "skip the event stream (sensor CSVs only)");
  cmd.run = [args]() { return RunInspect(*args); };
  return cmd;
}

}  // namespace evortho::tools
