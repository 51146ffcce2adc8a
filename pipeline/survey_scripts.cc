// Slurm job scripts for a split-merge plan (see survey_plan.h). Every task
// is a plain evortho command on files in the plan folder, which must be on
// a filesystem every node sees.
#include <algorithm>
#include <cctype>
#include <filesystem>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "pipeline/survey_plan.h"

namespace evortho {
namespace fs = std::filesystem;

bool SlurmScriptOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (evortho_path.empty()) return fail("the evortho binary's path is needed");
  if (output_path.empty()) return fail("the output mosaic's path is needed");
  if (part_cpus < 1 || part_cpus > 1024) return fail("cpus per part must be in [1, 1024]");
  if (part_mem_mb < 64 || tile_mem_mb < 64) return fail("memory requests must be >= 64 MB");
  if (part_time_min < 1 || tile_time_min < 1) return fail("time limits must be >= 1 minute");
  if (tiles_per_task < 1) return fail("tiles per task must be >= 1");
  for (char c : partition)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == ','))
      return fail("partition names are letters, digits, '_', '-' and ','");
  return true;
}

namespace {

// 'text' for bash, single quotes escaped.
std::string Quote(const std::string& text) {
  std::string out = "'";
  for (char c : text) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string Header(const std::string& name, const std::string& array, int cpus, int mem_mb,
                   int time_min, const std::string& log, const std::string& partition) {
  Str s;
  s << "#!/bin/bash\n"
    << "#SBATCH --job-name=" << name << "\n";
  if (!array.empty()) s << "#SBATCH --array=" << array << "\n";
  s << "#SBATCH --cpus-per-task=" << cpus << "\n"
    << "#SBATCH --mem=" << mem_mb << "M\n"
    << "#SBATCH --time=" << time_min << "\n"
    << "#SBATCH --output=" << log << "\n";
  if (!partition.empty()) s << "#SBATCH --partition=" << partition << "\n";
  s << "set -euo pipefail\n";
  return s;
}

}  // namespace

SlurmScriptSummary WriteSlurmScripts(const SlurmScriptOptions& options,
                                     const std::string& plan_dir) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "slurm options");
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  const std::string plan_abs = fs::absolute(plan_dir).lexically_normal().string();
  const std::string exe = Quote(options.evortho_path), pq = Quote(plan_abs);
  SlurmScriptSummary s;
  s.dir = plan_abs + "/slurm";
  fs::create_directories(s.dir + "/logs");
  const int parts = static_cast<int>(plan.parts.size());
  const int tiles = plan.grid.num_tiles();
  s.part_tasks = parts;
  s.tile_tasks = (tiles + options.tiles_per_task - 1) / options.tiles_per_task;
  const std::string logs = s.dir + "/logs/";
  auto write = [&](const std::string& name, const std::string& text) {
    WriteTextFileAtomic(s.dir + "/" + name, text);
    fs::permissions(s.dir + "/" + name, fs::perms::owner_exec | fs::perms::group_exec,
                    fs::perm_options::add);
    s.files.push_back(s.dir + "/" + name);
  };
  write("parts.sbatch", Header("evortho-part", "0-" + std::to_string(parts - 1), options.part_cpus,
                               options.part_mem_mb, options.part_time_min, logs + "part-%a.log",
                               options.partition) +
                            "exec " + exe + " --threads \"${SLURM_CPUS_PER_TASK:-1}\" build-part " +
                            pq + " \"$SLURM_ARRAY_TASK_ID\"\n");
  write("balance.sbatch", Header("evortho-balance", "", 1, options.tile_mem_mb,
                                 options.tile_time_min, logs + "balance.log", options.partition) +
                              exe + " --threads 1 align " + pq + " && exec " + exe +
                              " --threads 1 balance " + pq + "\n");
  write(
      "tiles.sbatch",
      Header("evortho-tiles", "0-" + std::to_string(s.tile_tasks - 1), 1, options.tile_mem_mb,
             options.tile_time_min, logs + "tiles-%a.log", options.partition) +
          (Str() << "first=$((SLURM_ARRAY_TASK_ID * " << options.tiles_per_task << "))\n"
                 << "last=$((first + " << options.tiles_per_task - 1 << "))\n"
                 << "if [ \"$last\" -gt " << tiles - 1 << " ]; then last=" << tiles - 1 << "; fi\n")
              .str() +
          "exec " + exe + " --threads 1 merge-tile " + pq + " $(seq \"$first\" \"$last\")\n");
  write("finish.sbatch", Header("evortho-finish", "", 1, options.tile_mem_mb, options.part_time_min,
                                logs + "finish.log", options.partition) +
                             "exec " + exe + " --threads 1 finish " + pq + " -o " +
                             Quote(fs::absolute(options.output_path).string()) + "\n");
  write("submit.sh",
        "#!/bin/bash\n"
        "# Submits the plan's jobs: parts -> balance -> tiles -> finish, each stage\n"
        "# after the previous one succeeded (--dependency=afterok).\n"
        "set -euo pipefail\n"
        "cd \"$(dirname \"$0\")\"\n"
        "submit() { local id; id=$(sbatch --parsable \"$@\"); echo \"${id%%;*}\"; }\n"
        "parts=$(submit parts.sbatch)\n"
        "balance=$(submit --dependency=afterok:\"$parts\" balance.sbatch)\n"
        "tiles=$(submit --dependency=afterok:\"$balance\" tiles.sbatch)\n"
        "finish=$(submit --dependency=afterok:\"$tiles\" finish.sbatch)\n"
        "echo \"submitted: parts $parts, balance $balance, tiles $tiles, finish $finish\"\n");
  LogInfo("slurm", Str() << "scripts in " << s.dir << ": " << s.part_tasks << " part tasks, "
                         << s.tile_tasks << " tile tasks; submit with " << s.dir << "/submit.sh");
  return s;
}

}  // namespace evortho
