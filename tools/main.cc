// evortho: event-camera and RGB orthomosaic engine, command-line front end.
#include <omp.h>

#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/logging.h"
#include "tools/commands.h"
#include "tools/option_checks.h"
#include "tools/terminal_sink.h"

#ifndef EVORTHO_VERSION
#define EVORTHO_VERSION "unknown"
#endif

namespace evortho::tools {
namespace {
GlobalOptions g_options;
}
const GlobalOptions& Globals() { return g_options; }

Command NotImplementedCommand(CLI::App& parent, const std::string& name,
                              const std::string& description, const std::string& issue) {
  Command cmd;
  cmd.app = parent.add_subcommand(name, description + " (not built yet)");
  cmd.app->allow_extras();
  cmd.run = [name, issue]() {
    std::fprintf(stderr, "evortho %s: not built yet (see issue %s)\n", name.c_str(), issue.c_str());
    return 2;
  };
  return cmd;
}
}  // namespace evortho::tools

int main(int argc, char** argv) {
  using namespace evortho;
  using namespace evortho::tools;
  CLI::App app{"evortho: orthomosaics from RGB and event cameras", "evortho"};
  app.set_version_flag("--version", std::string("evortho ") + EVORTHO_VERSION);
  app.require_subcommand(1);
  app.fallthrough();
  app.add_option("--log-level", g_options.log_level, "debug, info, warning or error")
      ->check(CLI::IsMember({"debug", "info", "warning", "error"}));
  app.add_option("--log-format", g_options.log_format,
                 "text (progress bars / plain lines) or json (one object per line)")
      ->check(CLI::IsMember({"text", "json"}));
  app.add_flag("-q,--quiet", g_options.quiet, "only warnings and errors");
  app.add_option("--threads", g_options.threads,
                 "worker threads (0 = all cores; more than the cores is capped with a warning)")
      ->check(FiniteRange(0, 65536));

  std::vector<Command> commands = {
      AddBuildCommand(app),     AddPrepareCommand(app),  AddSyncCommand(app),
      AddInspectCommand(app),   AddSimulateCommand(app), AddEvalCommand(app),
      AddEvalPosesCommand(app), AddCompareCommand(app),  AddDemoCommand(app)};
  for (Command& c : AddSurveyCommands(app)) commands.push_back(c);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }

  InstallTerminalSink(g_options);
  if (g_options.threads > 0) {
    std::string warning;
    g_options.threads = EffectiveThreads(g_options.threads, &warning);
    if (!warning.empty()) LogWarning("evortho", warning);
    omp_set_num_threads(g_options.threads);
  }

  for (const auto& cmd : commands) {
    if (!cmd.app->parsed()) continue;
    try {
      return cmd.run();
    } catch (const Cancelled&) {
      const int sig = CancelSignal();
      const std::string stage = LastStage();
      std::fprintf(stderr,
                   "evortho %s: cancelled by %s%s; no output written, temporary files removed\n",
                   cmd.app->get_name().c_str(),
                   sig == SIGTERM  ? "SIGTERM"
                   : sig == SIGHUP ? "SIGHUP"
                   : sig == SIGINT ? "SIGINT (Ctrl-C)"
                                   : "the caller",
                   stage.empty() ? "" : (" during stage '" + stage + "'").c_str());
      return sig > 0 ? 128 + sig : 130;
    } catch (const Error& e) {
      std::fprintf(stderr, "evortho %s: error: %s\n", cmd.app->get_name().c_str(), e.what());
      return 1;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "evortho %s: internal error: %s\n", cmd.app->get_name().c_str(),
                   e.what());
      return 3;
    }
  }
  return 0;
}
