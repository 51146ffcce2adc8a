// evortho eval MOSAIC --reference REF: register a mosaic to a reference and
// report the seeds' metrics (PSNR colour/gray, SSIM, non-zero pixels), the
// coverage, local shifts and the reference -> mosaic similarity (scale,
// rotation, translation: absolute with --geo). A failed registration is a result (exit 0 with
// status "registration_failed"; exit code 4 with --fail-on-registration).
#include <fstream>
#include <iostream>
#include <memory>

#include "core/error.h"
#include "eval/evaluation.h"
#include "io/image_io.h"
#include "io/output_paths.h"
#include "tools/commands.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct EvalCliOptions {
  std::string mosaic;
  std::string reference;
  std::string points;
  bool points_map = false;
  bool use_auto = false;
  bool use_geo = false;
  bool same_grid = false;
  std::string json_path;
  std::string diff_path;
  bool fail_exit = false;
  EvalOptions eval;
};

int Run(EvalCliOptions& o) {
  const int modes = int(!o.points.empty()) + int(o.use_auto) + int(o.use_geo) + int(o.same_grid);
  if (modes > 1) throw Error("choose one of --points, --auto, --geo, --same-grid");
  OutputPathOptions po;
  po.input_files = {o.mosaic, o.reference, o.points, o.eval.dsm_ref_path};
  if (!o.json_path.empty()) CheckOutputFile(o.json_path, "--json", po);
  if (!o.diff_path.empty()) CheckOutputFile(o.diff_path, "--diff", po);
  EvalOptions eo = o.eval;
  eo.diff_path = o.diff_path;
  if (modes == 1) {
    eo.method_given = true;
    if (!o.points.empty()) {
      eo.registration.method = RegistrationMethod::kPoints;
      eo.registration.points_path = o.points;
      eo.registration.points_map_units = o.points_map;
    } else if (o.use_auto) {
      eo.registration.method = RegistrationMethod::kAuto;
    } else if (o.use_geo) {
      eo.registration.method = RegistrationMethod::kGeo;
    } else {
      eo.registration.method = RegistrationMethod::kSameGrid;
    }
  }
  std::string why;
  if (!eo.Check(&why)) throw Error(why);
  const EvalSummary s = EvaluateFiles(eo, o.mosaic, o.reference);
  std::cout << EvalSummaryText(s);
  if (!o.diff_path.empty() && s.ok()) std::cout << "diff figure:  " << o.diff_path << "\n";
  if (!o.json_path.empty()) {
    WriteTextFileAtomic(o.json_path, EvalSummaryToJson(s).dump(2) + "\n");
    std::cout << "json:         " << o.json_path << "\n";
  }
  return (!s.ok() && o.fail_exit) ? 4 : 0;
}

}  // namespace

Command AddEvalCommand(CLI::App& parent) {
  auto o = std::make_shared<EvalCliOptions>();
  Command cmd;
  cmd.app = parent.add_subcommand(
      "eval",
      "evaluate a mosaic against a reference (PSNR, SSIM, coverage, shifts, and the scale, "
      "rotation and translation of the reference -> mosaic similarity)");
  auto* app = cmd.app;
  app->add_option("mosaic", o->mosaic, "mosaic raster (GeoTIFF, PNG, ...)")
      ->required()
      ->check(CLI::ExistingFile);
  app->add_option("--reference,-r", o->reference, "reference raster")
      ->required()
      ->check(CLI::ExistingFile);
  app->add_option("--points", o->points,
                  "CSV of >= 5 pairs mosaic_x,mosaic_y,ref_x,ref_y (pixels, "
                  "0,0 = centre of the top-left pixel)")
      ->check(CLI::ExistingFile);
  app->add_flag("--points-map", o->points_map,
                "the --points values are map coordinates in each raster's CRS");
  app->add_flag("--auto", o->use_auto, "SIFT + RANSAC homography");
  app->add_flag("--geo", o->use_geo,
                "through the georeferencing (default when both are georeferenced)");
  app->add_flag("--same-grid", o->same_grid, "the mosaic is already in the reference pixel grid");
  app->add_option("--json", o->json_path, "write the summary as JSON");
  app->add_option("--diff", o->diff_path, "write reference | registered | difference as PNG");
  app->add_option("--patch", o->eval.shifts.patch_px, "local-shift patch size (reference px)")
      ->check(CLI::Range(16, 1024));
  app->add_option("--dsm-ref", o->eval.dsm_ref_path,
                  "reference DSM (any CRS): local shifts also split into elevated "
                  "patches (roofs) and the rest")
      ->check(CLI::ExistingFile);
  app->add_option("--elevated", o->eval.elevated_threshold_m,
                  "with --dsm-ref: a patch is elevated above the DSM's median + this (m)")
      ->check(FiniteRange(0, 1000, "m"));
  app->add_option("--min-inliers", o->eval.registration.auto_options.min_inliers,
                  "auto registration: minimum RANSAC inliers")
      ->check(CLI::Range(4, 100000));
  app->add_flag("--fail-on-registration", o->fail_exit, "exit with code 4 when registration fails");
  cmd.run = [o]() { return Run(*o); };
  return cmd;
}

}  // namespace evortho::tools
