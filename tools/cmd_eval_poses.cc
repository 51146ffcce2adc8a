// evortho eval-poses FRAMES --estimated POSES --truth TRUTH: camera centre and
// rotation errors of a build's poses (WORK/poses.csv) against known poses
// (the simulator's truth/poses.csv, an RTK/INS log): absolute errors and the
// layout scale always, with --similarity also after a similarity alignment.
#include <iostream>
#include <memory>

#include "eval/pose_files.h"
#include "io/image_io.h"
#include "io/output_paths.h"
#include "tools/commands.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct EvalPosesArgs {
  std::string frames;
  std::string estimated;
  std::string truth;
  std::string json_path;
  PoseFilesOptions options;
};

int Run(const EvalPosesArgs& a) {
  OutputPathOptions po;
  po.input_files = {a.estimated, a.truth, a.options.camera_path, a.options.gnss_path};
  po.input_folders = {a.frames};
  po.allow_inside_input_folder = true;  // a JSON there is not read back as an image
  if (!a.json_path.empty()) CheckOutputFile(a.json_path, "--json", po);
  const PoseFilesSummary s = EvaluatePoseFiles(a.options, a.frames, a.estimated, a.truth);
  std::cout << "estimated: " << s.estimated.num_matched << "/" << s.num_images << " images from "
            << a.estimated << "\ntruth:     " << s.truth.num_matched << "/" << s.num_images
            << " images from " << a.truth << (s.truth.by_time ? " (by time)" : "") << "\n"
            << s.eval.BriefReport() << "\n";
  if (!a.json_path.empty()) WriteTextFileAtomic(a.json_path, PoseEvalJson(s.eval).dump(2) + "\n");
  return 0;
}

}  // namespace

Command AddEvalPosesCommand(CLI::App& parent) {
  auto a = std::make_shared<EvalPosesArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "eval-poses", "camera pose errors of a build (WORK/poses.csv) against known poses");
  auto* app = cmd.app;
  app->add_option("frames", a->frames, "the frames folder the poses belong to")
      ->required()
      ->check(CLI::ExistingDirectory);
  app->add_option("--estimated,-e", a->estimated, "estimated poses (WORK/poses.csv of a build)")
      ->required()
      ->check(CLI::ExistingFile);
  app->add_option("--truth,-t", a->truth, "true poses (same layouts as build --poses)")
      ->required()
      ->check(CLI::ExistingFile);
  app->add_option("--sensor", a->options.truth_sensor,
                  "rows of this sensor in the truth file (simulator: events = cam0, rgb = cam1)");
  app->add_option("--camera", a->options.camera_path,
                  "Kalibr camchain (default: camera.yaml in the folder)");
  app->add_option("--gnss", a->options.gnss_path,
                  "GNSS file (default: geo.csv/geo.txt in the folder, EXIF)");
  app->add_flag("--similarity", a->options.eval.align_similarity,
                "also report the errors after aligning the estimated centres to the truth by "
                "a similarity (removes scale and height errors; the absolute figures come "
                "first)");
  app->add_option(
         "--ground-alt", a->options.estimated_ground_alt_m,
         "the build's ground height (m, the poses' datum: report.json output.ground_alt_m); "
         "with --true-ground-alt the cameras' heights above ground are compared too")
      ->check(FiniteRange(-1000, 20000, "m"));
  app->add_option("--true-ground-alt", a->options.true_ground_alt_m,
                  "the true ground height (m; simulator: options.ground_height_m in "
                  "truth/meta.json)")
      ->check(FiniteRange(-1000, 20000, "m"));
  app->add_option("--json", a->json_path, "write the figures and per-image errors as JSON");
  cmd.run = [a]() { return Run(*a); };
  return cmd;
}

}  // namespace evortho::tools
