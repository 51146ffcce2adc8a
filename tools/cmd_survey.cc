// Split-merge surveys (issue 17, docs/scale.md): evortho plan, build-part,
// balance, merge-tile, finish, slurm-script and run-plan (the local runner).
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "core/error.h"
#include "core/logging.h"
#include "io/output_paths.h"
#include "pipeline/survey_align.h"
#include "pipeline/survey_merge.h"
#include "pipeline/survey_part.h"
#include "pipeline/survey_plan.h"
#include "tools/commands.h"
#include "tools/option_binder.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace fs = std::filesystem;
namespace {

std::string SelfExecutable() {
  std::error_code ec;
  const fs::path p = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw Error("cannot find the evortho binary (/proc/self/exe)");
  return p.string();
}

double ParseResolution(const std::string& text) {
  if (text == "auto") return 0;
  char* end = nullptr;
  const double r = std::strtod(text.c_str(), &end);
  if (end == text.c_str() || *end || !(r > 0) || !(r <= 100))
    throw Error("must be a number of metres in (0, 100] or 'auto', got '" + text + "'", "",
                "--resolution");
  return r;
}

void BindSlurmOptions(OptionBinder& bind, SlurmScriptOptions* o) {
  bind.Value("--part-cpus", &o->part_cpus, "Slurm: CPUs per part task")->check(CLI::Range(1, 1024));
  bind.Value("--part-mem-mb", &o->part_mem_mb, "Slurm: memory per part task (MB)")
      ->check(CLI::Range(64, 1 << 24));
  bind.Value("--part-time-min", &o->part_time_min, "Slurm: time limit per part task (min)")
      ->check(CLI::Range(1, 1 << 20));
  bind.Value("--tile-mem-mb", &o->tile_mem_mb, "Slurm: memory per tile task (MB)")
      ->check(CLI::Range(64, 1 << 24));
  bind.Value("--tile-time-min", &o->tile_time_min, "Slurm: time limit per tile task (min)")
      ->check(CLI::Range(1, 1 << 20));
  bind.Value("--tiles-per-task", &o->tiles_per_task, "Slurm: tiles merged by one array task")
      ->check(CLI::Range(1, 1 << 20));
  bind.Optional("--partition", &o->partition, "Slurm partition (default: the cluster's)");
}

struct PlanArgs {
  std::string frames_dir, plan_dir, resolution;
  SurveyPlanOptions options;
  bool slurm = false;
  bool show = false;
  std::string mosaic;  // for the finish job; default PLAN/mosaic.tif
  SlurmScriptOptions slurm_options;
};

Command AddPlanCommand(CLI::App& parent) {
  auto a = std::make_shared<PlanArgs>();
  SurveyPlanOptions& o = a->options;
  a->resolution = o.resolution_m > 0 ? DefaultText(o.resolution_m) : "auto";
  Command cmd;
  cmd.app = parent.add_subcommand(
      "plan", "split a frames folder into overlapping parts on one output grid (docs/scale.md)");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("frames", a->frames_dir, "frames folder (as for build)")->required();
  app->add_option("-o,--output", a->plan_dir, "plan folder PLAN (plan.json, parts/K/images.txt)")
      ->required();
  bind.Optional("--max-images", &o.max_images_per_part,
                "parts of at most N images, overlap included (or --parts)")
      ->check(CLI::Range(2, 1 << 30));
  bind.Optional("--parts", &o.num_parts, "exactly K parts (or --max-images)")
      ->check(CLI::Range(1, 1 << 20));
  bind.Value("--overlap-m", &o.overlap_m,
             "images taken beyond a part's core on each cut side (m); 0 = the median footprint")
      ->check(FiniteRange(0, 1e5, "m"));
  bind.Value("--resolution", &a->resolution, "output cell size in metres, or 'auto' (median GSD)");
  bind.Value("--tile-size", &o.tile_size_px, "output tile size (px): the merge unit")
      ->check(MultipleInRange(16, 64, 4096));
  bind.Optional("--margin-m", &o.extent_margin_m,
                "ground margin around the footprints for the grid (m; default 10 % of a footprint)")
      ->check(FiniteRange(0, 1e5, "m"));
  bind.Optional("--gnss", &o.input.gnss_path, "GNSS file (as for build)");
  bind.Optional("--camera", &o.input.camera_path, "Kalibr camchain (as for build)");
  app->add_flag("--slurm", a->slurm, "also write the Slurm job scripts (PLAN/slurm/)");
  app->add_flag("--show", a->show,
                "also draw the plan: PLAN/plan.png (parts, overlaps, tiles, images)");
  bind.Optional("--mosaic", &a->mosaic, "mosaic the finish job writes (default PLAN/mosaic.tif)");
  BindSlurmOptions(bind, &a->slurm_options);
  cmd.run = [a]() {
    SurveyPlanOptions o = a->options;
    o.resolution_m = ParseResolution(a->resolution);
    if (a->show) o.picture_max_px = 1600;
    // The plan folder is rewritten (parts/, tiles/ of an older plan removed):
    // never the frames folder or inside it.
    OutputPathOptions po;
    po.input_folders = {a->frames_dir};
    po.input_files = {o.input.gnss_path, o.input.camera_path};
    CheckOutputFolder(a->plan_dir, "-o", po, {"parts", "tiles", "slurm", "logs"});
    const SurveyPlanSummary s = PlanSurvey(o, a->frames_dir, a->plan_dir);
    std::printf("plan: %s\n  %s\n", s.plan_path.c_str(), s.BriefReport().c_str());
    if (!s.picture_path.empty()) std::printf("picture: %s\n", s.picture_path.c_str());
    for (const PlanPart& p : s.plan.parts)
      std::printf("  part %d: %zu images (%d in its core)\n", p.index, p.images.size(),
                  p.num_core_images);
    if (a->slurm) {
      SlurmScriptOptions so = a->slurm_options;
      so.evortho_path = SelfExecutable();
      so.output_path = a->mosaic.empty() ? a->plan_dir + "/mosaic.tif" : a->mosaic;
      const SlurmScriptSummary ss = WriteSlurmScripts(so, a->plan_dir);
      std::printf("slurm: %s/submit.sh (%d part tasks, %d tile tasks)\n", ss.dir.c_str(),
                  ss.part_tasks, ss.tile_tasks);
    }
    return 0;
  };
  return cmd;
}

struct BuildPartArgs {
  std::string plan_dir;
  int part = 0;
  SurveyPartOptions options;
};

Command AddBuildPartCommand(CLI::App& parent) {
  auto a = std::make_shared<BuildPartArgs>();
  BuildOptions& o = a->options.build;
  Command cmd;
  cmd.app = parent.add_subcommand("build-part",
                                  "build part K of a plan onto the plan's grid (PLAN/parts/K/)");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("plan", a->plan_dir, "plan folder")->required();
  app->add_option("part", a->part, "part index K")->required()->check(CLI::NonNegativeNumber);
  bind.Enum("--mode", &o.mode, {{"sfm", BuildMode::kSfm}, {"direct", BuildMode::kDirect}},
            "sfm (structure from motion seeded by GNSS) or direct (GNSS + attitude only)");
  bind.Flag("--no-cache", &o.read_cache, false, "recompute instead of resuming from parts/K/work");
  bind.Flag("--no-report", &o.write_report, false, "do not write the part's report");
  cmd.run = [a]() {
    SurveyPartOptions o = a->options;
    o.build.ortho.num_threads = Globals().threads;
    const SurveyPartSummary s = BuildSurveyPart(o, a->plan_dir, a->part);
    std::printf("%s\n  mosaic: %s\n", s.BriefReport().c_str(), s.mosaic_path.c_str());
    return 0;
  };
  return cmd;
}

Command AddAlignCommand(CLI::App& parent) {
  auto plan_dir = std::make_shared<std::string>();
  auto options = std::make_shared<PartAlignOptions>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "align", "bring the built parts into one frame through their shared images (and GNSS)");
  OptionBinder bind(cmd.app);
  cmd.app->add_option("plan", *plan_dir, "plan folder")->required();
  bind.Enum("--model", &options->model,
            {{"similarity", PartAlignModel::kSimilarity},
             {"translation", PartAlignModel::kTranslation},
             {"none", PartAlignModel::kNone}},
            "per part: similarity (translation, scale, yaw), translation, or none");
  bind.Value("--gnss-weight", &options->gnss_weight,
             "weight of an image's GNSS position against a shared image (the gauge)")
      ->check(FiniteRange(0, 1e6, ""));
  bind.Value("--fix-part", &options->fixed_part,
             "gauge: hold part K fixed; -1 = the GNSS mean of all images")
      ->check(CLI::Range(-1, 1 << 20));
  bind.Value("--huber-m", &options->huber_m,
             "shared-image residual beyond which it counts linearly (m); 0 = plain least squares")
      ->check(FiniteRange(0, 1e5, "m"));
  cmd.run = [plan_dir, options]() {
    const PartAlignment a = AlignParts(*options, *plan_dir);
    std::printf(
        "part alignment: %s/part_align.json (%s, %d shared images, residual median %.4f m -> "
        "%.4f m, max %.4f m -> %.4f m)\n",
        plan_dir->c_str(), PartAlignModelName(a.model).c_str(), a.shared_pairs, a.before_median_m,
        a.after_median_m, a.before_max_m, a.after_max_m);
    for (size_t k = 0; k < a.transforms.size(); ++k) {
      const PartTransform& t = a.transforms[k];
      std::printf("  part %zu: shift %.4f %.4f m, scale %.6f, yaw %.4f deg\n", k, t.t_m.x(),
                  t.t_m.y(), t.scale(), t.yaw_rad() * 180 / M_PI);
    }
    return 0;
  };
  return cmd;
}

Command AddBalanceCommand(CLI::App& parent) {
  auto plan_dir = std::make_shared<std::string>();
  auto options = std::make_shared<PartGainsOptions>();
  Command cmd;
  cmd.app = parent.add_subcommand("balance",
                                  "solve one gain per part and channel from the parts' overlaps");
  OptionBinder bind(cmd.app);
  cmd.app->add_option("plan", *plan_dir, "plan folder")->required();
  bind.Value("--sample-step", &options->sample_step_px, "sample every N-th overlap pixel")
      ->check(CLI::Range(1, 1024));
  cmd.run = [plan_dir, options]() {
    const PartGains g = BalanceParts(*options, *plan_dir);
    std::printf("part gains: %s/part_gains.json (%d pairs, largest step %.2f %% -> %.2f %%)\n",
                plan_dir->c_str(), g.num_pairs, 100 * g.max_step_before, 100 * g.max_step_after);
    return 0;
  };
  return cmd;
}

struct MergeArgs {
  std::string plan_dir;
  std::vector<int> tiles;
  MergeTileOptions options;
};

Command AddMergeTileCommand(CLI::App& parent) {
  auto a = std::make_shared<MergeArgs>();
  MergeTileOptions& o = a->options;
  Command cmd;
  cmd.app = parent.add_subcommand("merge-tile", "blend tiles T... of the plan grid from the parts");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("plan", a->plan_dir, "plan folder")->required();
  app->add_option("tiles", a->tiles, "tile indices (row-major over the plan grid)")
      ->required()
      ->check(CLI::NonNegativeNumber);
  bind.Value("--blend-width-m", &o.blend_width_m,
             "cross-fade width across a part border (m); 0 = half the plan's overlap")
      ->check(FiniteRange(0, 1e5, "m"));
  bind.Value("--edge-feather", &o.edge_feather_px, "weight ramp from a part's no-data edge (px)")
      ->check(CLI::Range(1, 4096));
  bind.Flag("--no-gains", &o.apply_gains, false, "do not apply the part gains");
  cmd.run = [a]() {
    for (int t : a->tiles) {
      const MergeTileSummary s = MergeTile(a->options, a->plan_dir, t);
      std::printf("tile %d: %d parts, %lld px -> %s\n", t, s.num_parts,
                  static_cast<long long>(s.covered_pixels), s.path.c_str());
    }
    return 0;
  };
  return cmd;
}

struct FinishArgs {
  std::string plan_dir, output;
  FinishOptions options;
  bool overviews = false;
  double vrt_above_mpx = 0;
};

Command AddFinishCommand(CLI::App& parent) {
  auto a = std::make_shared<FinishArgs>();
  Command cmd;
  cmd.app =
      parent.add_subcommand("finish", "write the merged tiles as one GeoTIFF and PLAN/survey.json");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("plan", a->plan_dir, "plan folder")->required();
  app->add_option("-o,--output", a->output, "output GeoTIFF")->required();
  app->add_flag("--overviews", a->overviews, "build overviews (2, 4, 8, 16)");
  bind.Flag("--cog", &a->options.geotiff.cog, true, "write a Cloud Optimized GeoTIFF");
  bind.Value("--vrt-above-mpx", &a->vrt_above_mpx,
             "grids above this many megapixels: a VRT of the tiles (OUTPUT.vrt); 0 = never (an "
             "output ending in .vrt always is one)")
      ->check(FiniteRange(0, 1e9, "MPx"));
  cmd.run = [a]() {
    OutputPathOptions po;
    po.input_folders = {a->plan_dir + "/tiles", a->plan_dir + "/parts"};
    po.replaceable_magics = TiffMagics();
    CheckOutputFile(a->output, "-o", po);
    FinishOptions o = a->options;
    if (a->overviews) o.geotiff.overview_factors = {2, 4, 8, 16};
    o.vrt_above_px = static_cast<int64_t>(std::llround(a->vrt_above_mpx * 1e6));
    const FinishSummary s = FinishSurvey(o, a->plan_dir, a->output);
    std::printf("mosaic: %s\n  %s\nsummary: %s\n", s.output_path.c_str(), s.BriefReport().c_str(),
                s.survey_json_path.c_str());
    return 0;
  };
  return cmd;
}

Command AddSlurmScriptCommand(CLI::App& parent) {
  auto plan_dir = std::make_shared<std::string>();
  auto mosaic = std::make_shared<std::string>();
  auto options = std::make_shared<SlurmScriptOptions>();
  Command cmd;
  cmd.app = parent.add_subcommand("slurm-script",
                                  "write Slurm job scripts for a plan (PLAN/slurm/submit.sh)");
  OptionBinder bind(cmd.app);
  cmd.app->add_option("plan", *plan_dir, "plan folder")->required();
  bind.Optional("--mosaic", mosaic.get(), "mosaic the finish job writes (default PLAN/mosaic.tif)");
  BindSlurmOptions(bind, options.get());
  cmd.run = [plan_dir, mosaic, options]() {
    SlurmScriptOptions so = *options;
    so.evortho_path = SelfExecutable();
    so.output_path = mosaic->empty() ? *plan_dir + "/mosaic.tif" : *mosaic;
    const SlurmScriptSummary s = WriteSlurmScripts(so, *plan_dir);
    std::printf("slurm: %s/submit.sh (%d part tasks, %d tile tasks)\n", s.dir.c_str(), s.part_tasks,
                s.tile_tasks);
    return 0;
  };
  return cmd;
}

}  // namespace

std::vector<Command> AddSurveyCommands(CLI::App& parent) {
  return {AddPlanCommand(parent),        AddBuildPartCommand(parent), AddAlignCommand(parent),
          AddBalanceCommand(parent),     AddMergeTileCommand(parent), AddFinishCommand(parent),
          AddSlurmScriptCommand(parent), AddRunPlanCommand(parent)};
}

}  // namespace evortho::tools
