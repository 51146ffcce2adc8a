#include "events/sync.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <unordered_map>

#include "core/error.h"
#include "core/logging.h"
#include "io/csv.h"
#include "io/event_reader.h"
#include "io/image_io.h"

namespace evortho {

bool SyncOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (gap_pattern.empty()) return fail("gap_pattern must not be empty");
  for (int g : gap_pattern)
    if (g < 1) return fail("gap_pattern entries must be >= 1 missing pulses");
  if (!(period_s > 0) || !std::isfinite(period_s)) return fail("period_s must be > 0");
  if (!(slot_tolerance > 0 && slot_tolerance < 0.5))
    return fail("slot_tolerance must be in (0, 0.5)");
  if (!(outlier_sigma > 0)) return fail("outlier_sigma must be > 0");
  if (!(min_outlier_threshold_s >= 0)) return fail("min_outlier_threshold_s must be >= 0");
  if (min_matched_pulses < 2) return fail("min_matched_pulses must be >= 2");
  if (reference.empty()) return fail("reference sensor must be named");
  if (trigger_edge < -1 || trigger_edge > 1) return fail("trigger_edge must be -1, 0 or 1");
  return true;
}

namespace {

// Relative slots of the pulses following `a`, by rounding each step to a
// whole number of periods (robust to drift: errors do not accumulate).
// Stops once a slot beyond `max_slot` is reached. rel[j - a] = -1 marks a
// pulse off the train.
std::vector<int64_t> RelativeSlots(const std::vector<double>& t, size_t a, double period,
                                   double tol, int64_t max_slot) {
  std::vector<int64_t> rel;
  rel.push_back(0);
  size_t last = a;
  int64_t last_slot = 0;
  for (size_t j = a + 1; j < t.size(); ++j) {
    const double d = (t[j] - t[last]) / period;
    const double k = std::round(d);
    if (k < 1 || std::abs(d - k) > tol) {
      rel.push_back(-1);
      continue;
    }
    last_slot += static_cast<int64_t>(k);
    last = j;
    rel.push_back(last_slot);
    if (last_slot > max_slot) break;
  }
  return rel;
}

}  // namespace

PulseSlots AssignPulseSlots(const std::vector<double>& t, const SyncOptions& options,
                            const std::string& source) {
  std::string error;
  if (!options.Check(&error)) throw Error("invalid sync options: " + error);
  for (size_t i = 0; i < t.size(); ++i) {
    if (!std::isfinite(t[i]))
      throw Error(Str() << "pulse " << i << " has a non-finite time", source, "t");
    if (i > 0 && t[i] < t[i - 1])
      throw Error(Str() << "pulse times are not sorted (pulse " << i << ")", source, "t");
  }
  const std::vector<int64_t> pattern = SyncPulseSlots(options.gap_pattern, 1);
  const int64_t s_last = pattern.back();
  constexpr int64_t kRegularCheck = 10;  // regular slots checked after the pattern
  constexpr int64_t kRegularNeeded = 7;
  std::vector<bool> is_pattern(s_last + 1, false);
  for (int64_t s : pattern) is_pattern[s] = true;

  const double period = options.period_s;
  const double tol = options.slot_tolerance;
  int64_t found_a = -1, found_s = -1;
  for (size_t a = 0; a < t.size() && found_a < 0; ++a) {
    const std::vector<int64_t> rel = RelativeSlots(t, a, period, tol, s_last + kRegularCheck);
    // Hypotheses: pulse a is pattern pulse s (s > 0: the earlier ones lost).
    for (int64_t s : pattern) {
      int silent_hits = 0, present = 0, regular = 0;
      for (int64_t r : rel) {
        if (r < 0) continue;
        const int64_t slot = r + s;
        if (slot <= s_last) {
          if (is_pattern[slot])
            ++present;
          else
            ++silent_hits;
        } else if (slot <= s_last + kRegularCheck) {
          ++regular;
        }
      }
      if (silent_hits == 0 && present >= static_cast<int>(pattern.size()) - 1 &&
          regular >= kRegularNeeded) {
        found_a = static_cast<int64_t>(a);
        found_s = s;
        break;
      }
    }
  }
  if (found_a < 0)
    throw Error(
        Str() << "sync start pattern (gaps " <<
            [&] {
              std::string p;
              for (int g : options.gap_pattern) p += (p.empty() ? "" : ",") + std::to_string(g);
              return p;
            }()
              << " missing pulses at " << 1.0 / period << " Hz) not found in " << t.size()
              << " pulses",
        source, "t");

  PulseSlots out;
  out.slot.assign(t.size(), -1);
  out.anchor_index = found_s == 0 ? found_a : -1;
  // Sequential assignment from the anchor; the local period is re-estimated
  // from the assigned pulses so that long dropouts survive clock drift.
  size_t last = static_cast<size_t>(found_a);
  int64_t last_slot = found_s;
  out.slot[last] = last_slot;
  double period_est = period;
  const size_t first = last;
  for (size_t j = last + 1; j < t.size(); ++j) {
    const double d = (t[j] - t[last]) / period_est;
    const double k = std::round(d);
    if (k < 1 || std::abs(d - k) > tol) continue;  // spurious pulse
    last_slot += static_cast<int64_t>(k);
    last = j;
    out.slot[j] = last_slot;
    if (last_slot - out.slot[first] >= 100)
      period_est = (t[j] - t[first]) / double(last_slot - out.slot[first]);
  }
  for (int64_t s : out.slot) (s >= 0 ? out.num_assigned : out.num_unassigned)++;
  return out;
}

ClockModel FitClock(const std::vector<double>& x_in, const std::vector<double>& y_in,
                    const SyncOptions& options) {
  EVORTHO_CHECK(x_in.size() == y_in.size());
  const size_t n = x_in.size();
  ClockModel m;
  m.matched = static_cast<int64_t>(n);
  if (n < 2) return m;
  // Fit d = t_ref - t_local = a + b (t_local - x0): centred for precision.
  const double x0 = x_in[0];
  std::vector<double> x(n), d(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = x_in[i] - x0;
    d[i] = y_in[i] - x_in[i];
  }
  std::vector<bool> inlier(n, true);
  double a = 0, b = 0;
  std::vector<double> r(n);
  for (int iter = 0; iter < 20; ++iter) {
    double sw = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
    for (size_t i = 0; i < n; ++i) {
      if (!inlier[i]) continue;
      sw += 1;
      sx += x[i];
      sy += d[i];
    }
    const double mx = sx / sw, my = sy / sw;
    for (size_t i = 0; i < n; ++i) {
      if (!inlier[i]) continue;
      sxx += (x[i] - mx) * (x[i] - mx);
      sxy += (x[i] - mx) * (d[i] - my);
    }
    b = sxx > 0 ? sxy / sxx : 0;
    a = my - b * mx;
    for (size_t i = 0; i < n; ++i) r[i] = d[i] - (a + b * x[i]);
    // MAD of the inlier residuals.
    std::vector<double> abs_r;
    for (size_t i = 0; i < n; ++i)
      if (inlier[i]) abs_r.push_back(std::abs(r[i]));
    std::nth_element(abs_r.begin(), abs_r.begin() + abs_r.size() / 2, abs_r.end());
    const double mad = abs_r[abs_r.size() / 2];
    const double threshold =
        std::max(options.min_outlier_threshold_s, options.outlier_sigma * 1.4826 * mad);
    bool changed = false;
    for (size_t i = 0; i < n; ++i) {
      const bool in = std::abs(r[i]) <= threshold;
      if (in != inlier[i]) changed = true;
      inlier[i] = in;
    }
    if (std::count(inlier.begin(), inlier.end(), true) < 2) {
      std::fill(inlier.begin(), inlier.end(), true);
      break;
    }
    if (!changed) break;
  }
  // t_ref = t_local + a + b (t_local - x0) = (1 + b) t_local + (a - b x0).
  m.drift_ppm = b * 1e6;
  m.offset_s = a - b * x0;
  double ss = 0;
  int64_t used = 0;
  for (size_t i = 0; i < n; ++i) {
    if (!inlier[i]) {
      ++m.rejected;
      continue;
    }
    ss += r[i] * r[i];
    m.residual_max_s = std::max(m.residual_max_s, std::abs(r[i]));
    ++used;
  }
  m.residual_rms_s = used ? std::sqrt(ss / used) : 0;
  return m;
}

std::vector<ClockModel> SynchroniseClocks(const std::map<std::string, std::vector<double>>& pulses,
                                          const std::map<std::string, std::string>& sources,
                                          const SyncOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw Error("invalid sync options: " + error);
  auto source_of = [&](const std::string& s) {
    const auto it = sources.find(s);
    return it == sources.end() ? s : it->second;
  };
  const auto ref_it = pulses.find(options.reference);
  if (ref_it == pulses.end())
    throw Error("no sync pulses for the reference sensor '" + options.reference + "'", "",
                "--reference");
  std::map<std::string, PulseSlots> slots;
  for (const auto& [sensor, t] : pulses) {
    slots[sensor] = AssignPulseSlots(t, options, source_of(sensor));
    LogInfo("sync", Str() << sensor << ": " << t.size() << " pulses, " << slots[sensor].num_assigned
                          << " on the train"
                          << (slots[sensor].anchor_index < 0 ? " (anchor pulse lost)" : ""));
  }
  const std::vector<double>& t_ref = ref_it->second;
  std::unordered_map<int64_t, double> ref_by_slot;
  const PulseSlots& rs = slots[options.reference];
  for (size_t i = 0; i < t_ref.size(); ++i)
    if (rs.slot[i] >= 0) ref_by_slot[rs.slot[i]] = t_ref[i];

  std::vector<ClockModel> clocks;
  for (const auto& [sensor, t] : pulses) {
    const PulseSlots& ps = slots[sensor];
    std::vector<double> x, y;
    for (size_t i = 0; i < t.size(); ++i) {
      if (ps.slot[i] < 0) continue;
      const auto it = ref_by_slot.find(ps.slot[i]);
      if (it == ref_by_slot.end()) continue;
      x.push_back(t[i]);
      y.push_back(it->second);
    }
    if (static_cast<int>(x.size()) < options.min_matched_pulses)
      throw Error(Str() << "only " << x.size() << " pulses of '" << sensor
                        << "' match the reference '" << options.reference << "' (need "
                        << options.min_matched_pulses << ")",
                  source_of(sensor), "t");
    ClockModel m = sensor == options.reference ? ClockModel() : FitClock(x, y, options);
    m.sensor = sensor;
    m.source = source_of(sensor);
    m.pulses = static_cast<int64_t>(t.size());
    m.matched = static_cast<int64_t>(x.size());
    // A residual near the period means pulses were paired with the wrong
    // slots: refuse rather than write a wrong clock.
    if (m.residual_rms_s > 0.25 * options.period_s)
      throw Error(Str() << "clock fit of '" << sensor << "' leaves " << m.residual_rms_s
                        << " s RMS residual: pulses do not form a consistent train",
                  m.source, "t");
    clocks.push_back(m);
  }
  return clocks;
}

std::string SyncSummary::BriefReport() const {
  std::string s = Str() << "reference clock: " << reference << "\n";
  for (const ClockModel& c : clocks) {
    char buf[512];
    std::snprintf(buf, sizeof(buf),
                  "  %-10s offset %+.9f s, drift %+.3f ppm, %lld/%lld pulses matched, "
                  "%lld rejected, residual RMS %.2f us (max %.2f us)\n",
                  c.sensor.c_str(), c.offset_s, c.drift_ppm, static_cast<long long>(c.matched),
                  static_cast<long long>(c.pulses), static_cast<long long>(c.rejected),
                  c.residual_rms_s * 1e6, c.residual_max_s * 1e6);
    s += buf;
  }
  if (!clocks_path.empty()) s += "clocks: " + clocks_path + "\n";
  if (!applied_dir.empty()) s += "synchronised sequence: " + applied_dir + "\n";
  return s;
}

namespace {

std::string YamlQuote(const std::string& s) {
  std::string q = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') q += '\\';
    q += c;
  }
  return q + "\"";
}

std::vector<double> ReadPulseCsv(const std::string& path) {
  const CsvTable table = CsvTable::Read(path);
  const int ct = table.Column("t");
  std::vector<double> t(table.NumRows());
  for (size_t r = 0; r < table.NumRows(); ++r) t[r] = table.GetDouble(r, ct);
  return t;
}

}  // namespace

std::string ClocksYaml(const SyncSummary& summary, const SyncOptions& options) {
  std::string y;
  y += "# evortho sync: t_reference = (1 + drift_ppm * 1e-6) * t_local + "
       "offset_s\n";
  y += "reference: " + summary.reference + "\n";
  char buf[1024];
  std::snprintf(buf, sizeof(buf), "period_s: %.9g\n", options.period_s);
  y += buf;
  y += "gap_pattern: [";
  for (size_t i = 0; i < options.gap_pattern.size(); ++i)
    y += (i ? ", " : "") + std::to_string(options.gap_pattern[i]);
  y += "]\nsensors:\n";
  for (const ClockModel& c : summary.clocks) {
    std::snprintf(buf, sizeof(buf),
                  "  %s:\n    source: %s\n    offset_s: %.9f\n    drift_ppm: %.6f\n"
                  "    pulses_recorded: %lld\n    pulses_matched: %lld\n"
                  "    pulses_rejected: %lld\n    residual_rms_s: %.3e\n"
                  "    residual_max_s: %.3e\n",
                  c.sensor.c_str(), YamlQuote(c.source).c_str(), c.offset_s, c.drift_ppm,
                  static_cast<long long>(c.pulses), static_cast<long long>(c.matched),
                  static_cast<long long>(c.rejected), c.residual_rms_s, c.residual_max_s);
    y += buf;
  }
  return y;
}

SyncSummary SyncSequence(const SyncOptions& options, const std::string& seq_dir,
                         const std::string& apply_dir) {
  namespace fs = std::filesystem;
  Timer timer;
  std::string error;
  if (!options.Check(&error)) throw Error("invalid sync options: " + error);
  std::error_code ec;
  if (!fs::is_directory(seq_dir, ec)) throw Error("sequence folder not found", seq_dir);
  const fs::path sync_dir = fs::path(seq_dir) / "sync";
  if (!fs::is_directory(sync_dir, ec))
    throw Error("no sync/ folder with <sensor>.csv pulse times", sync_dir.string());

  std::map<std::string, std::vector<double>> pulses;
  std::map<std::string, std::string> sources;
  std::vector<fs::path> csvs;
  for (const auto& e : fs::directory_iterator(sync_dir, ec))
    if (e.is_regular_file() && e.path().extension() == ".csv") csvs.push_back(e.path());
  std::sort(csvs.begin(), csvs.end());
  for (const fs::path& p : csvs) {
    const std::string sensor = p.stem().string();
    pulses[sensor] = ReadPulseCsv(p.string());
    sources[sensor] = p.string();
  }
  // The event camera's own trigger events, when the recording has them.
  std::string recording;
  try {
    recording = ResolveEventRecording(seq_dir);
  } catch (const Error&) {
  }
  if (!recording.empty()) {
    auto reader = OpenEventReader(recording);
    std::vector<double> t;
    for (const Trigger& tr : reader->Triggers()) {
      if (options.trigger_edge >= 0 && tr.value != options.trigger_edge) continue;
      if (options.trigger_id >= 0 && tr.id != options.trigger_id) continue;
      t.push_back(tr.t_us * 1e-6);
    }
    if (!t.empty()) {
      if (pulses.count("events"))
        LogWarning("sync",
                   "using the trigger events of " + recording + ", not " + sources["events"]);
      pulses["events"] = t;
      sources["events"] = recording;
    }
  }
  if (pulses.empty())
    throw Error(
        "no pulse times: sync/ has no <sensor>.csv and the recording no "
        "triggers",
        sync_dir.string());

  SyncSummary summary;
  summary.reference = options.reference;
  summary.clocks = SynchroniseClocks(pulses, sources, options);
  summary.clocks_path = (sync_dir / "clocks.yaml").string();
  WriteTextFileAtomic(summary.clocks_path, ClocksYaml(summary, options));

  if (!apply_dir.empty()) {
    if (fs::exists(apply_dir, ec) && fs::equivalent(fs::path(apply_dir), fs::path(seq_dir), ec))
      throw Error("the synchronised copy must not overwrite the sequence", apply_dir, "--apply");
    const bool has_rgb = fs::is_directory(fs::path(seq_dir) / "rgb", ec);
    fs::create_directories(has_rgb ? fs::path(apply_dir) / "rgb" : fs::path(apply_dir), ec);
    if (ec) throw Error("cannot create folder: " + ec.message(), apply_dir, "--apply");
    std::map<std::string, const ClockModel*> by_sensor;
    for (const ClockModel& c : summary.clocks) by_sensor[c.sensor] = &c;
    const std::vector<std::pair<std::string, std::string>> data = {{"imu", "imu.csv"},
                                                                   {"gnss", "gnss.csv"},
                                                                   {"range", "range.csv"},
                                                                   {"rgb", "rgb/frames.csv"}};
    std::vector<std::string> rewritten;
    for (const auto& [sensor, rel] : data) {
      const fs::path in = fs::path(seq_dir) / rel;
      if (!fs::is_regular_file(in, ec)) continue;
      const auto it = by_sensor.find(sensor);
      if (it == by_sensor.end()) {
        LogWarning("sync",
                   Str() << rel << ": no sync pulses for '" << sensor << "', copied unchanged");
        continue;
      }
      const CsvTable table = CsvTable::Read(in.string());
      const int ct = table.Column("t");
      std::vector<std::vector<std::string>> rows(table.NumRows());
      for (size_t r = 0; r < table.NumRows(); ++r) {
        rows[r].resize(table.header().size());
        for (size_t c = 0; c < table.header().size(); ++c)
          rows[r][c] = static_cast<int>(c) == ct
                           ? FormatDouble(it->second->ToReference(table.GetDouble(r, ct)), 16)
                           : table.GetString(r, static_cast<int>(c));
      }
      const std::string out = (fs::path(apply_dir) / rel).string();
      WriteCsvAtomic(out, table.header(), rows);
      rewritten.push_back(rel);
      summary.applied_files.push_back(out);
    }
    // Everything else is linked, so the copy is a complete sequence folder.
    auto link = [&](const fs::path& from, const fs::path& to) {
      fs::remove(to, ec);
      fs::create_symlink(fs::absolute(from), to, ec);
      if (ec) throw Error("cannot create symlink: " + ec.message(), to.string());
    };
    for (const auto& e : fs::directory_iterator(seq_dir, ec)) {
      const std::string name = e.path().filename().string();
      if (name == "sync" || name == "rgb") continue;
      // The copy may live inside the sequence: never link it into itself.
      if (fs::equivalent(e.path(), fs::path(apply_dir), ec)) continue;
      if (std::find(rewritten.begin(), rewritten.end(), name) != rewritten.end()) continue;
      link(e.path(), fs::path(apply_dir) / name);
    }
    const fs::path rgb = fs::path(seq_dir) / "rgb";
    if (fs::is_directory(rgb, ec)) {
      for (const auto& e : fs::directory_iterator(rgb, ec)) {
        const std::string name = e.path().filename().string();
        if (name == "frames.csv" &&
            std::find(rewritten.begin(), rewritten.end(), "rgb/frames.csv") != rewritten.end())
          continue;
        link(e.path(), fs::path(apply_dir) / "rgb" / name);
      }
    }
    if (options.reference != "events" && by_sensor.count("events"))
      LogWarning("sync", "the event recording stays on its own clock (see clocks.yaml)");
    summary.applied_dir = apply_dir;
  }
  summary.seconds = timer.ElapsedSeconds();
  LogInfo("sync", Str() << summary.clocks.size() << " clocks fitted against '" << summary.reference
                        << "' in " << summary.seconds << " s");
  return summary;
}

}  // namespace evortho
