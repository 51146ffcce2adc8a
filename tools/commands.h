// Each subcommand lives in its own cmd_<name>.cc and registers itself here.
#pragma once

#include <functional>
#include <vector>

#include <CLI/CLI.hpp>

namespace evortho::tools {

// Global options shared by all commands (set in main.cc).
struct GlobalOptions {
  std::string log_level = "info";   // debug|info|warning|error
  std::string log_format = "text";  // text|json
  bool quiet = false;
  int threads = 0;  // 0 = all cores
};
const GlobalOptions& Globals();

// A registered subcommand: the CLI11 sub-app and the function run when it
// was chosen. `run` returns the process exit code; evortho::Error escaping it
// is printed as one line by main() with exit code 1.
struct Command {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

Command AddBuildCommand(CLI::App& parent);
Command AddPrepareCommand(CLI::App& parent);
Command AddSyncCommand(CLI::App& parent);
Command AddInspectCommand(CLI::App& parent);
Command AddSimulateCommand(CLI::App& parent);
Command AddEvalCommand(CLI::App& parent);
Command AddEvalPosesCommand(CLI::App& parent);
Command AddCompareCommand(CLI::App& parent);
Command AddDemoCommand(CLI::App& parent);
// Split-merge surveys (cmd_survey.cc): plan, build-part, balance, merge-tile,
// finish, slurm-script and run-plan (cmd_run_plan.cc).
std::vector<Command> AddSurveyCommands(CLI::App& parent);
Command AddRunPlanCommand(CLI::App& parent);

// For commands not built yet: says so and exits with code 2.
Command NotImplementedCommand(CLI::App& parent, const std::string& name,
                              const std::string& description, const std::string& issue);

}  // namespace evortho::tools
