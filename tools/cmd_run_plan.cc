// evortho run-plan PLAN -j N: the local runner of a split-merge plan. Runs
// the same commands the Slurm scripts run (build-part per part, balance,
// merge-tile over tile groups, finish) as child processes of this machine,
// at most N at a time; each child's output goes to PLAN/logs/.
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <thread>

#include "core/error.h"
#include "core/logging.h"
#include "pipeline/survey_plan.h"
#include "tools/commands.h"
#include "tools/option_binder.h"

namespace evortho::tools {
namespace fs = std::filesystem;
namespace {

struct Task {
  std::vector<std::string> args;  // after argv[0]
  std::string log_path;
};

pid_t Spawn(const std::string& exe, const Task& task) {
  std::vector<char*> argv;
  argv.push_back(const_cast<char*>(exe.c_str()));
  for (const std::string& a : task.args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) throw Error("cannot start a process (fork failed)");
  if (pid == 0) {
    const int fd = open(task.log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    execv(exe.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

// Runs the tasks, at most `jobs` at a time; throws naming the first task
// that failed (after the running ones ended).
void RunTasks(const std::string& exe, const std::vector<Task>& tasks, int jobs,
              const std::string& stage) {
  std::map<pid_t, size_t> running;
  size_t next = 0, done = 0;
  std::string failure;
  while (done < tasks.size()) {
    while (failure.empty() && next < tasks.size() && static_cast<int>(running.size()) < jobs) {
      running[Spawn(exe, tasks[next])] = next;
      ++next;
    }
    if (running.empty()) break;
    int status = 0;
    const pid_t pid = waitpid(-1, &status, 0);
    if (pid < 0) throw Error("waiting for a child process failed");
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const Task& t = tasks[it->second];
    running.erase(it);
    ++done;
    if (!(WIFEXITED(status) && WEXITSTATUS(status) == 0) && failure.empty())
      failure = Str() << "evortho " << t.args[2] << " " << t.args[3] << " failed (exit "
                      << (WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status))
                      << "); see " << t.log_path;
    LogInfo("run-plan", Str() << stage << ": " << done << "/" << tasks.size() << " done");
  }
  if (!failure.empty()) throw Error(failure, "", stage);
}

struct RunPlanArgs {
  std::string plan_dir, mosaic;
  int jobs = 2;
  bool rebuild = false;
};

int RunPlan(const RunPlanArgs& a) {
  const SurveyPlan plan = ReadSurveyPlan(a.plan_dir);
  const std::string exe = fs::read_symlink("/proc/self/exe").string();
  const std::string logs = a.plan_dir + "/logs";
  fs::create_directories(logs);
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  const int threads =
      Globals().threads > 0 ? Globals().threads : std::max(1, cores / std::max(1, a.jobs));
  const std::string th = std::to_string(threads);
  std::vector<Task> parts;
  for (const PlanPart& p : plan.parts) {
    if (!a.rebuild && fs::exists(PlanPartDir(a.plan_dir, p.index) + "/part.json")) continue;
    parts.push_back({{"--threads", th, "build-part", a.plan_dir, std::to_string(p.index)},
                     logs + "/part-" + std::to_string(p.index) + ".log"});
  }
  RunTasks(exe, parts, a.jobs, "parts");
  RunTasks(exe, {{{"--threads", "1", "align", a.plan_dir}, logs + "/align.log"}}, 1, "align");
  RunTasks(exe, {{{"--threads", "1", "balance", a.plan_dir}, logs + "/balance.log"}}, 1, "balance");
  // Tiles in one contiguous group per job (fewer process starts).
  const int n = plan.grid.num_tiles();
  const int groups = std::min(n, a.jobs);
  std::vector<Task> tiles;
  for (int g = 0; g < groups; ++g) {
    Task t{{"--threads", "1", "merge-tile", a.plan_dir},
           logs + "/tiles-" + std::to_string(g) + ".log"};
    for (int i = g * n / groups; i < (g + 1) * n / groups; ++i) t.args.push_back(std::to_string(i));
    tiles.push_back(t);
  }
  RunTasks(exe, tiles, a.jobs, "tiles");
  const std::string mosaic = a.mosaic.empty() ? a.plan_dir + "/mosaic.tif" : a.mosaic;
  RunTasks(exe, {{{"--threads", th, "finish", a.plan_dir, "-o", mosaic}, logs + "/finish.log"}}, 1,
           "finish");
  std::printf("mosaic: %s\n  %zu parts built, %d tiles merged; summary %s/survey.json\n",
              mosaic.c_str(), parts.size(), n, a.plan_dir.c_str());
  return 0;
}

}  // namespace

Command AddRunPlanCommand(CLI::App& parent) {
  auto a = std::make_shared<RunPlanArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "run-plan", "run a plan on this machine: parts, balance, tiles, finish as processes");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("plan", a->plan_dir, "plan folder")->required();
  bind.Value("-j,--jobs", &a->jobs, "processes at a time")->check(CLI::Range(1, 4096));
  bind.Optional("--mosaic", &a->mosaic, "output GeoTIFF (default PLAN/mosaic.tif)");
  app->add_flag("--rebuild", a->rebuild, "build every part again (default: skip built parts)");
  cmd.run = [a]() { return RunPlan(*a); };
  return cmd;
}

}  // namespace evortho::tools
