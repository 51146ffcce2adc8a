// evortho sync SEQ: fit every sensor's clock from the recorded sync pulses.
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "core/error.h"
#include "events/sync.h"
#include "io/output_paths.h"
#include "tools/commands.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct SyncArgs {
  std::string seq;
  std::string apply;
  std::string pattern;  // "3,5,2"
  SyncOptions options;
  bool json = false;
};

std::vector<int> ParsePattern(const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ',')) {
    try {
      size_t pos = 0;
      const int v = std::stoi(item, &pos);
      if (pos != item.size()) throw std::invalid_argument(item);
      out.push_back(v);
    } catch (const std::exception&) {
      throw Error("expected comma-separated numbers of missing pulses, got '" + text + "'", "",
                  "--gap-pattern");
    }
  }
  return out;
}

int RunSync(SyncArgs& a) {
  if (!a.pattern.empty()) a.options.gap_pattern = ParsePattern(a.pattern);
  std::string error;
  if (!a.options.Check(&error)) throw Error(error, "", "options");
  if (!a.apply.empty()) {
    OutputPathOptions po;
    po.input_folders = {a.seq};
    CheckOutputFolder(a.apply, "--apply", po);
  }
  const SyncSummary s = SyncSequence(a.options, a.seq, a.apply);
  if (a.json) {
    nlohmann::json j;
    j["reference"] = s.reference;
    j["clocks_path"] = s.clocks_path;
    j["applied_dir"] = s.applied_dir;
    j["applied_files"] = s.applied_files;
    for (const ClockModel& c : s.clocks) {
      j["sensors"][c.sensor] = {{"source", c.source},
                                {"offset_s", c.offset_s},
                                {"drift_ppm", c.drift_ppm},
                                {"pulses", c.pulses},
                                {"matched", c.matched},
                                {"rejected", c.rejected},
                                {"residual_rms_s", c.residual_rms_s},
                                {"residual_max_s", c.residual_max_s}};
    }
    std::printf("%s\n", j.dump(2).c_str());
  } else {
    std::printf("%s", s.BriefReport().c_str());
  }
  return 0;
}

}  // namespace

Command AddSyncCommand(CLI::App& parent) {
  auto args = std::make_shared<SyncArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand("sync",
                                  "align sensor clocks from sync pulses "
                                  "(SEQ/sync/<sensor>.csv and the event "
                                  "camera's triggers); writes SEQ/sync/clocks.yaml");
  CLI::App* app = cmd.app;
  app->add_option("seq", args->seq, "sequence folder")->required();
  app->add_option("--apply", args->apply,
                  "write a synchronised copy of the sequence here (CSVs with t on the "
                  "reference clock, other files symlinked)");
  app->add_option("--reference", args->options.reference,
                  "sensor whose clock becomes the common clock ('events' = "
                  "event camera)")
      ->capture_default_str();
  app->add_option("--gap-pattern", args->pattern,
                  "missing pulses after the anchor pulse and each pattern "
                  "pulse (default 3,5,2)");
  app->add_option("--period", args->options.period_s, "pulse period in seconds")
      ->check(FiniteRange(0, 10, "s", true))
      ->capture_default_str();
  app->add_option("--tolerance", args->options.slot_tolerance,
                  "max pulse jitter as a fraction of the period")
      ->check(FiniteRange(0, 0.5, "", true))
      ->capture_default_str();
  app->add_option("--outlier-sigma", args->options.outlier_sigma,
                  "reject fit residuals beyond this many robust sigmas")
      ->check(FiniteRange(0, 1000, "", true))
      ->capture_default_str();
  app->add_option("--trigger-edge", args->options.trigger_edge,
                  "event-camera trigger edge: 1 rising, 0 falling, -1 both")
      ->check(FiniteRange(-1, 1))
      ->capture_default_str();
  app->add_option("--trigger-id", args->options.trigger_id, "event-camera trigger channel (-1 any)")
      ->check(FiniteRange(-1, 32767))
      ->capture_default_str();
  app->add_flag("--json", args->json, "print the clock models as JSON");
  cmd.run = [args]() { return RunSync(*args); };
  return cmd;
}

}  // namespace evortho::tools
