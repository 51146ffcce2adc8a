// evortho build DIR -o mosaic.tif: frames folder -> georeferenced orthomosaic.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "core/error.h"
#include "core/logging.h"
#include "io/frames_folder.h"
#include "io/image_io.h"
#include "io/output_paths.h"
#include "pipeline/build.h"
#include "tools/commands.h"
#include "tools/option_binder.h"
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

// The library's options, bound to the options below (tools/option_binder.h:
// their defaults are the library's), and what only the CLI has.
struct BuildArgs {
  std::string frames_dir;
  std::string output;
  BuildOptions options;
  // Spellings that map onto several fields, initialised from `options`.
  std::string resolution;  // metres or "auto" (ortho.resolution_m <= 0)
  std::string exposure;    // frame | block | none (ortho.exposure)
  bool overviews = false;
  bool extras = false;
  bool overwrite = false;
  bool force = false;
};

// Refuses outputs that would destroy something, before any work (io/output_paths.h),
// and removes temporaries that killed runs left at the output paths.
void CheckBuildOutputs(const BuildArgs& a) {
  const BuildOptions& o = a.options;
  const std::string& work_dir = o.work_dir;
  const std::string& write_dsm = o.ortho.write_dsm_path;
  OutputPathOptions po;
  po.input_files = {o.input.gnss_path, o.input.camera_path, o.poses_path,
                    o.gcp_path,        o.checkpoints_path,  o.ortho.dsm_path};
  po.input_folders = {a.frames_dir};
  if (std::filesystem::is_directory(a.frames_dir))
    for (const std::string& name : ListImageFiles(a.frames_dir))
      po.input_files.push_back((std::filesystem::path(a.frames_dir) / name).string());
  po.allow_inside_input_folder = a.force;
  po.overwrite = a.overwrite;
  po.replaceable_magics = TiffMagics();
  CheckOutputFile(a.output, "-o", po);
  if (!write_dsm.empty()) CheckOutputFile(write_dsm, "--write-dsm", po);
  // Side outputs named after the mosaic: never an input or a non-file.
  po.replaceable_magics.clear();
  std::vector<std::string> side = {".report.json", ".report.md", ".overlap.png", ".cameras.png"};
  if (a.extras)
    side.insert(side.end(),
                {".footprints.geojson", ".seamlines.geojson", ".preview.png", ".labels.tif"});
  for (const std::string& suffix : side) CheckOutputFile(a.output + suffix, "-o", po);
  CheckOutputFolder(work_dir.empty() ? a.output + ".work" : work_dir,
                    work_dir.empty() ? "-o" : "--work", po);
  std::vector<std::string> outputs = {a.output, write_dsm};
  for (const std::string& suffix : side) outputs.push_back(a.output + suffix);
  const std::string work = work_dir.empty() ? a.output + ".work" : work_dir;
  for (const char* sub : {"", "/features", "/sparse", "/sfm"})
    if (std::filesystem::is_directory(work + sub)) outputs.push_back(work + sub);
  for (const std::string& out : outputs) {
    if (out.empty()) continue;
    for (const std::string& removed : RemoveStaleTemporaries(out))
      LogWarning("build", "removed " + removed + ", a temporary file left by a killed run");
  }
}

int RunBuild(const BuildArgs& a) {
  BuildOptions o = a.options;
  if (a.resolution == "auto") {
    o.ortho.resolution_m = 0;
  } else {
    char* end = nullptr;
    const double r = std::strtod(a.resolution.c_str(), &end);
    if (end == a.resolution.c_str() || *end || !(r > 0) || !(r <= 1000))
      throw Error("must be a number of metres in (0, 1000] or 'auto', got '" + a.resolution + "'",
                  "", "--resolution");
    o.ortho.resolution_m = r;
  }
  if (!o.ortho.dsm_path.empty()) o.ortho.surface = SurfaceKind::kDsm;
  o.ortho.exposure.enabled = a.exposure != "none";
  if (a.exposure != "none") o.ortho.exposure.mode = ExposureModeFromName(a.exposure);
  if (a.overviews) o.ortho.geotiff.overview_factors = {2, 4, 8, 16};
  o.ortho.num_threads = Globals().threads;
  if (a.extras) {
    o.ortho.footprints_geojson_path = a.output + ".footprints.geojson";
    o.ortho.seamlines_geojson_path = a.output + ".seamlines.geojson";
    o.ortho.preview_path = a.output + ".preview.png";
    o.ortho.labels_path = a.output + ".labels.tif";
  }
  CheckBuildOutputs(a);

  const BuildSummary s = BuildMosaic(o, a.frames_dir, a.output);
  std::printf("mosaic: %s\n", s.ortho.output_path.c_str());
  std::printf(
      "  %d x %d px at %.4f m/px, EPSG:%d, %d frames used, %s mode, %.1f s, peak memory %.0f MB\n",
      s.ortho.width, s.ortho.height, s.ortho.resolution_m, s.ortho.epsg, s.ortho.num_frames_used,
      s.mode_used.c_str(), s.seconds, s.peak_rss_bytes / 1048576.0);
  if (!s.report_md_path.empty()) std::printf("report: %s\n", s.report_md_path.c_str());
  return 0;
}

}  // namespace

Command AddBuildCommand(CLI::App& parent) {
  auto args = std::make_shared<BuildArgs>();
  BuildOptions& o = args->options;
  args->resolution = o.ortho.resolution_m > 0 ? DefaultText(o.ortho.resolution_m) : "auto";
  args->exposure = o.ortho.exposure.enabled ? ExposureModeName(o.ortho.exposure.mode) : "none";
  Command cmd;
  cmd.app = parent.add_subcommand("build", "build an orthomosaic GeoTIFF from a frames folder");
  CLI::App* app = cmd.app;
  OptionBinder bind(app);
  app->add_option("frames", args->frames_dir,
                  "frames folder (images, optional frames.csv, camera.yaml, geo.csv)")
      ->required();
  app->add_option(
         "-o,--output", args->output,
         "output GeoTIFF (e.g. mosaic.tif); an earlier GeoTIFF there is replaced atomically "
         "when the new one is complete, any other file only with --overwrite")
      ->required();
  app->add_flag("--overwrite", args->overwrite,
                "replace an existing -o / --write-dsm file even when it is not a GeoTIFF");
  app->add_flag("--force", args->force,
                "write outputs inside the frames folder (the next build would read a .tif mosaic "
                "there as an image)");
  bind.Optional("--gnss", &o.input.gnss_path,
                "GNSS file: track (t,lat,lon,alt[,h_acc,v_acc]), per image "
                "(file,lat,lon,alt[,yaw,pitch,roll]) or ODM geo.txt");
  bind.Optional("--camera", &o.input.camera_path,
                "Kalibr camchain YAML (cam0 used); default camera.yaml in the folder, else EXIF");
  bind.Value("--resolution", &args->resolution,
             "output cell size in metres (0, 1000], or 'auto' (median GSD)");
  bind.Enum("--mode", &o.mode, {{"sfm", BuildMode::kSfm}, {"direct", BuildMode::kDirect}},
            "sfm (structure from motion seeded by GNSS) or direct (GNSS + attitude only)");
  bind.Optional("--ground-alt", &o.direct.ground_alt_m,
                "ground altitude (m, GNSS altitude reference): fixes the ground height and, with "
                "the GNSS "
                "heights, the scale; default: estimated")
      ->check(FiniteRange(-1000, 20000, "m"));
  bind.Optional("--flight-height", &o.flight_height_m,
                "flying height above the mapped ground (m): the ground is the median GNSS altitude "
                "minus it")
      ->check(FiniteRange(0, 10000, "m", /*lo_open=*/true));
  app->add_option_function<double>(
         "--ground-sigma",
         [args](double v) {
           args->options.ground_alt_sigma_m = args->options.flight_height_sigma_m = v;
         },
         "sigma of --ground-alt (default " + DefaultText(o.ground_alt_sigma_m) +
             " m) or --flight-height (default " + DefaultText(o.flight_height_sigma_m) + " m)")
      ->check(FiniteRange(0, 1000, "m", /*lo_open=*/true));
  bind.Value("--min-agl", &o.selection.min_agl_m,
             "leave frames lower than this above the ground (m) out of the mosaic, as prepare "
             "does (take-off, landing; 0 keeps all); with direct poses also frames climbing "
             "or descending faster than 1.5 m/s")
      ->check(FiniteRange(0, 10000, "m"));
  bind.Flag("--strict", &o.input.strict, true,
            "corrupt images or images without position are errors, not warnings");
  bind.Optional("--poses", &o.poses_path, "known poses CSV (skips SfM)");
  bind.Optional("--gcp", &o.gcp_path,
                "ground control points, ODM gcp_list.txt (projection line, then geo_x geo_y geo_z "
                "im_x im_y image [name])");
  bind.Optional("--check-points", &o.checkpoints_path,
                "checkpoints in the gcp_list.txt format: held out of the adjustment, errors "
                "reported (RMSE X/Y/Z)");
  bind.Optional("--work", &o.work_dir, "work folder for caches (default <output>.work)");
  bind.Flag("--no-cache", &o.read_cache, false,
            "recompute features, matches and SfM instead of resuming from the work folder (caches "
            "are rewritten)");
  bind.Value("--tile-size", &o.ortho.tile_size, "output tile size in pixels")
      ->check(MultipleInRange(16, 64, 4096));
  bind.Enum(
      "--features", &o.sfm.features.type,
      NamedValues({FeatureType::kSift, FeatureType::kOrb, FeatureType::kAkaze}, FeatureTypeName),
      "feature type for SfM: sift (RootSIFT), orb or akaze");
  bind.Value("--gnss-bias-knots", &o.sfm.bundle.gnss_bias_knot_s,
             "model a slowly varying GNSS bias with knots every S seconds of frame time "
             "(Gauss-Markov, 60 s; 0 = off)")
      ->check(FiniteRange(0, 1e6, "s"));
  bind.Value("--gnss-sigma", &o.sfm.bundle.gnss_sigma_m,
             "GNSS position sigma (m) when the input has no h_acc/v_acc columns")
      ->check(FiniteRange(0, 1000, "m", /*lo_open=*/true));
  bind.Flag("--drop-unregistered", &o.sfm.drop_unregistered, true,
            "leave out frames SfM cannot register (default: keep their direct pose)");
  bind.Flag("--refine-calibration", &o.sfm.refine_calibrated_intrinsics, true,
            "also refine focal length, principal point and distortion of a "
            "Kalibr-calibrated camera (default: hold them)");
  bind.Optional("--poses-sensor", &o.poses_sensor,
                "rows of this sensor in a truth poses file (cam0 = event camera, cam1 = RGB)");
  bind.Enum("--surface", &o.ortho.surface,
            {{"plane", SurfaceKind::kPlane}, {"dsm", SurfaceKind::kDsm}},
            "plane (robust fit to the sparse points) or dsm (2.5D grid from them)");
  bind.Optional("--dsm", &o.ortho.dsm_path,
                "external DSM GeoTIFF (any CRS); implies --surface dsm");
  bind.Optional("--write-dsm", &o.ortho.write_dsm_path, "write the DSM used as a GeoTIFF");
  bind.Flag("--no-occlusion", &o.ortho.visibility.enabled, false,
            "with a DSM: do not test which frames a building hides a cell from");
  bind.Enum(
      "--blend", &o.ortho.blend.mode,
      NamedValues({BlendMode::kMultiband, BlendMode::kFeather, BlendMode::kNone}, BlendModeName),
      "multiband, feather or none");
  bind.Enum("--seams", &o.ortho.seams.mode,
            NamedValues({SeamMode::kGraphCut, SeamMode::kScore}, SeamModeName),
            "graphcut (seamlines moved through low-contrast areas on a coarse grid) or "
            "score (boundaries of the most-nadir view)");
  bind.Flag("--movers", &o.ortho.movers.enabled, true,
            "take pixels where the overlapping frames disagree strongly (a moving car) from one "
            "agreeing frame without blending (off by default: parallax on 3D objects disagrees "
            "too)");
  bind.Value("--max-gsd-ratio", &o.ortho.view_gsd.max_gsd_ratio,
             "leave cells transparent whose sharpest view's local GSD is coarser than this x "
             "the frames' median GSD at their image centres (0 = keep every cell any view "
             "sees; else >= 1)")
      ->check(FiniteRange(0, 1000));
  bind.Value("--gsd-weight", &o.ortho.view_gsd.gsd_weight,
             "weight of -ln(local GSD) in the view score: sharper views win (0 = most nadir "
             "and nearest centre only)")
      ->check(FiniteRange(0, 100, ""));
  bind.Value("--exposure", &args->exposure,
             "exposure compensation: frame (one gain per frame and channel), block (plus a "
             "smooth 8x8 field of block gains per frame: vignetting, uneven event frames) "
             "or none")
      ->check(CLI::IsMember({ExposureModeName(ExposureMode::kFrame),
                             ExposureModeName(ExposureMode::kBlock), std::string("none")}));
  bind.Enum(
      "--interpolation", &o.ortho.interpolation,
      {{"bilinear", OrthoInterpolation::kBilinear}, {"bicubic", OrthoInterpolation::kBicubic}},
      "bilinear or bicubic");
  app->add_flag("--overviews", args->overviews, "build overviews (2, 4, 8, 16)");
  bind.Flag("--cog", &o.ortho.geotiff.cog, true, "write a Cloud Optimized GeoTIFF");
  app->add_flag("--extras", args->extras,
                "also write footprints and seamlines GeoJSON, a PNG preview and the source frame "
                "of every pixel (<mosaic>.labels.tif, UInt16, image index + 1)");
  bind.Flag("--no-report", &o.write_report, false, "do not write <mosaic>.report.json/.md");
  cmd.run = [args]() { return RunBuild(*args); };
  return cmd;
}

}  // namespace evortho::tools
