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
#include "tools/option_checks.h"

namespace evortho::tools {
namespace {

struct BuildArgs {
  std::string frames_dir;
  std::string output;
  std::string gnss;
  std::string camera;
  std::string resolution = "0.01";
  std::string mode = "sfm";
  double ground_alt = std::nan("");
  double flight_height = std::nan("");
  double ground_sigma = std::nan("");
  double min_agl = 20;
  bool strict = false;
  std::string poses;
  std::string gcp, checkpoints;
  std::string work;
  bool no_cache = false;
  int tile_size = 512;
  std::string features = "sift";
  double gnss_sigma = 3.0;
  double gnss_bias_knots = 10;
  bool drop_unregistered = false;
  bool refine_calibration = false;
  std::string poses_sensor;
  bool no_report = false;
  std::string surface = "plane";
  std::string dsm;
  std::string write_dsm;
  bool no_occlusion = false;
  std::string blend = "multiband";
  std::string seams = "graphcut";
  std::string exposure = "frame";
  std::string interpolation = "bilinear";
  bool overviews = false;
  bool cog = false;
  bool extras = false;
  bool overwrite = false;
  bool force = false;
};

// Refuses outputs that would destroy something, before any work (io/output_paths.h),
// and removes temporaries that killed runs left at the output paths.
void CheckBuildOutputs(const BuildArgs& a) {
  OutputPathOptions po;
  po.input_files = {a.gnss, a.camera, a.poses, a.gcp, a.checkpoints, a.dsm};
  po.input_folders = {a.frames_dir};
  if (std::filesystem::is_directory(a.frames_dir))
    for (const std::string& name : ListImageFiles(a.frames_dir))
      po.input_files.push_back((std::filesystem::path(a.frames_dir) / name).string());
  po.allow_inside_input_folder = a.force;
  po.overwrite = a.overwrite;
  po.replaceable_magics = TiffMagics();
  CheckOutputFile(a.output, "-o", po);
  if (!a.write_dsm.empty()) CheckOutputFile(a.write_dsm, "--write-dsm", po);
  // Side outputs named after the mosaic: never an input or a non-file.
  po.replaceable_magics.clear();
  std::vector<std::string> side = {".report.json", ".report.md", ".overlap.png", ".cameras.png"};
  if (a.extras) side.insert(side.end(), {".footprints.geojson", ".seamlines.geojson", ".preview.png"});
  for (const std::string& suffix : side) CheckOutputFile(a.output + suffix, "-o", po);
  CheckOutputFolder(a.work.empty() ? a.output + ".work" : a.work, a.work.empty() ? "-o" : "--work", po);
  std::vector<std::string> outputs = {a.output, a.write_dsm};
  for (const std::string& suffix : side) outputs.push_back(a.output + suffix);
  const std::string work = a.work.empty() ? a.output + ".work" : a.work;
  for (const char* sub : {"", "/features", "/sparse", "/sfm"})
    if (std::filesystem::is_directory(work + sub)) outputs.push_back(work + sub);
  for (const std::string& out : outputs) {
    if (out.empty()) continue;
    for (const std::string& removed : RemoveStaleTemporaries(out))
      LogWarning("build", "removed " + removed + ", a temporary file left by a killed run");
  }
}

int RunBuild(const BuildArgs& a) {
  BuildOptions o;
  o.input.gnss_path = a.gnss;
  o.input.camera_path = a.camera;
  o.input.strict = a.strict;
  o.mode = a.mode == "direct" ? BuildMode::kDirect : BuildMode::kSfm;
  if (!std::isnan(a.ground_alt)) o.direct.ground_alt_m = a.ground_alt;
  if (!std::isnan(a.flight_height)) o.flight_height_m = a.flight_height;
  if (!std::isnan(a.ground_sigma)) o.ground_alt_sigma_m = o.flight_height_sigma_m = a.ground_sigma;
  o.selection.min_agl_m = a.min_agl;
  o.poses_path = a.poses;
  o.gcp_path = a.gcp;
  o.checkpoints_path = a.checkpoints;
  o.work_dir = a.work;
  o.read_cache = !a.no_cache;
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
  o.ortho.tile_size = a.tile_size;
  o.sfm.features.type = FeatureTypeFromName(a.features);
  o.sfm.bundle.gnss_sigma_m = a.gnss_sigma;
  o.sfm.bundle.gnss_bias_knot_s = a.gnss_bias_knots;
  o.sfm.drop_unregistered = a.drop_unregistered;
  o.sfm.refine_calibrated_intrinsics = a.refine_calibration;
  o.poses_sensor = a.poses_sensor;
  o.write_report = !a.no_report;
  o.ortho.surface = a.surface == "dsm" || !a.dsm.empty() ? SurfaceKind::kDsm : SurfaceKind::kPlane;
  o.ortho.dsm_path = a.dsm;
  o.ortho.write_dsm_path = a.write_dsm;
  o.ortho.visibility.enabled = !a.no_occlusion;
  o.ortho.blend.mode = BlendModeFromName(a.blend);
  o.ortho.seams.mode = SeamModeFromName(a.seams);
  o.ortho.exposure.enabled = a.exposure != "none";
  if (a.exposure != "none") o.ortho.exposure.mode = ExposureModeFromName(a.exposure);
  o.ortho.interpolation = a.interpolation == "bicubic" ? OrthoInterpolation::kBicubic : OrthoInterpolation::kBilinear;
  if (a.overviews) o.ortho.geotiff.overview_factors = {2, 4, 8, 16};
  o.ortho.geotiff.cog = a.cog;
  o.ortho.num_threads = Globals().threads;
  if (a.extras) {
    o.ortho.footprints_geojson_path = a.output + ".footprints.geojson";
    o.ortho.seamlines_geojson_path = a.output + ".seamlines.geojson";
    o.ortho.preview_path = a.output + ".preview.png";
  }
  CheckBuildOutputs(a);

  const BuildSummary s = BuildMosaic(o, a.frames_dir, a.output);
  std::printf("mosaic: %s\n", s.ortho.output_path.c_str());
  std::printf("  %d x %d px at %.4f m/px, EPSG:%d, %d frames used, %s mode, %.1f s, peak memory %.0f MB\n",
              s.ortho.width, s.ortho.height, s.ortho.resolution_m, s.ortho.epsg,
              s.ortho.num_frames_used, s.mode_used.c_str(), s.seconds,
              s.peak_rss_bytes / 1048576.0);
  if (!s.report_md_path.empty()) std::printf("report: %s\n", s.report_md_path.c_str());
  return 0;
}

}  // namespace

Command AddBuildCommand(CLI::App& parent) {
  auto args = std::make_shared<BuildArgs>();
  Command cmd;
  cmd.app = parent.add_subcommand("build", "build an orthomosaic GeoTIFF from a frames folder");
  CLI::App* app = cmd.app;
  app->add_option("frames", args->frames_dir, "frames folder (images, optional frames.csv, camera.yaml, geo.csv)")
      ->required();
  app->add_option("-o,--output", args->output,
                  "output GeoTIFF (e.g. mosaic.tif); an earlier GeoTIFF there is replaced atomically "
                  "when the new one is complete, any other file only with --overwrite")
      ->required();
  app->add_flag("--overwrite", args->overwrite,
                "replace an existing -o / --write-dsm file even when it is not a GeoTIFF");
  app->add_flag("--force", args->force,
                "write outputs inside the frames folder (the next build would read a .tif mosaic there as an image)");
  app->add_option("--gnss", args->gnss,
                  "GNSS file: track (t,lat,lon,alt[,h_acc,v_acc]), per image (file,lat,lon,alt[,yaw,pitch,roll]) or ODM geo.txt");
  app->add_option("--camera", args->camera, "Kalibr camchain YAML (cam0 used); default camera.yaml in the folder, else EXIF");
  app->add_option("--resolution", args->resolution,
                  "output cell size in metres (0, 1000], or 'auto' (median GSD)")
      ->capture_default_str();
  app->add_option("--mode", args->mode, "sfm (structure from motion seeded by GNSS) or direct (GNSS + attitude only)")
      ->check(CLI::IsMember({"sfm", "direct"}))
      ->capture_default_str();
  app->add_option("--ground-alt", args->ground_alt,
                  "ground altitude (m, GNSS altitude reference): fixes the ground height and, with the GNSS "
                  "heights, the scale; default: estimated")
      ->check(FiniteRange(-1000, 20000, "m"));
  app->add_option("--flight-height", args->flight_height,
                  "flying height above the mapped ground (m): the ground is the median GNSS altitude minus it")
      ->check(FiniteRange(0, 10000, "m", /*lo_open=*/true));
  app->add_option("--ground-sigma", args->ground_sigma,
                  "sigma of --ground-alt (default 0.5 m) or --flight-height (default 1 m)")
      ->check(FiniteRange(0, 1000, "m", /*lo_open=*/true));
  app->add_option("--min-agl", args->min_agl,
                  "leave frames lower than this above the ground (m) out of the mosaic, as prepare "
                  "does (take-off, landing; 0 keeps all); with direct poses also frames climbing "
                  "or descending faster than 1.5 m/s")
      ->check(FiniteRange(0, 10000, "m"))
      ->capture_default_str();
  app->add_flag("--strict", args->strict, "corrupt images or images without position are errors, not warnings");
  app->add_option("--poses", args->poses, "known poses CSV (skips SfM)");
  app->add_option("--gcp", args->gcp,
                  "ground control points, ODM gcp_list.txt (projection line, then geo_x geo_y geo_z im_x im_y image [name])");
  app->add_option("--check-points", args->checkpoints,
                  "checkpoints in the gcp_list.txt format: held out of the adjustment, errors reported (RMSE X/Y/Z)");
  app->add_option("--work", args->work, "work folder for caches (default <output>.work)");
  app->add_flag("--no-cache", args->no_cache,
                "recompute features, matches and SfM instead of resuming from the work folder (caches are rewritten)");
  app->add_option("--tile-size", args->tile_size, "output tile size in pixels")
      ->check(MultipleInRange(16, 64, 4096))
      ->capture_default_str();
  app->add_option("--features", args->features, "feature type for SfM: sift (RootSIFT), orb or akaze")
      ->check(CLI::IsMember({"sift", "orb", "akaze"}))
      ->capture_default_str();
  app->add_option("--gnss-bias-knots", args->gnss_bias_knots,
                  "model a slowly varying GNSS bias with knots every S seconds of frame time "
                  "(Gauss-Markov, 60 s; 0 = off)")
      ->check(FiniteRange(0, 1e6, "s"))
      ->capture_default_str();
  app->add_option("--gnss-sigma", args->gnss_sigma,
                  "GNSS position sigma (m) when the input has no h_acc/v_acc columns")
      ->check(FiniteRange(0, 1000, "m", /*lo_open=*/true))
      ->capture_default_str();
  app->add_flag("--drop-unregistered", args->drop_unregistered,
                "leave out frames SfM cannot register (default: keep their direct pose)");
  app->add_flag("--refine-calibration", args->refine_calibration,
                "also refine focal length, principal point and distortion of a "
                "Kalibr-calibrated camera (default: hold them)");
  app->add_option("--poses-sensor", args->poses_sensor,
                  "rows of this sensor in a truth poses file (cam0 = event camera, cam1 = RGB)");
  app->add_option("--surface", args->surface, "plane (robust fit to the sparse points) or dsm (2.5D grid from them)")
      ->check(CLI::IsMember({"plane", "dsm"}))
      ->capture_default_str();
  app->add_option("--dsm", args->dsm, "external DSM GeoTIFF (any CRS); implies --surface dsm");
  app->add_option("--write-dsm", args->write_dsm, "write the DSM used as a GeoTIFF");
  app->add_flag("--no-occlusion", args->no_occlusion,
                "with a DSM: do not test which frames a building hides a cell from");
  app->add_option("--blend", args->blend, "multiband, feather or none")
      ->check(CLI::IsMember({"multiband", "feather", "none"}))
      ->capture_default_str();
  app->add_option("--seams", args->seams,
                  "graphcut (seamlines moved through low-contrast areas on a coarse grid) or "
                  "score (boundaries of the most-nadir view)")
      ->check(CLI::IsMember({"graphcut", "score"}))
      ->capture_default_str();
  app->add_option("--exposure", args->exposure,
                  "exposure compensation: frame (one gain per frame and channel), block (plus a "
                  "smooth 8x8 field of block gains per frame: vignetting, uneven event frames) "
                  "or none")
      ->check(CLI::IsMember({"frame", "block", "none"}))
      ->capture_default_str();
  app->add_option("--interpolation", args->interpolation, "bilinear or bicubic")
      ->check(CLI::IsMember({"bilinear", "bicubic"}))
      ->capture_default_str();
  app->add_flag("--overviews", args->overviews, "build overviews (2, 4, 8, 16)");
  app->add_flag("--cog", args->cog, "write a Cloud Optimized GeoTIFF");
  app->add_flag("--extras", args->extras, "also write footprints and seamlines GeoJSON and a PNG preview");
  app->add_flag("--no-report", args->no_report, "do not write <mosaic>.report.json/.md");
  cmd.run = [args]() { return RunBuild(*args); };
  return cmd;
}

}  // namespace evortho::tools
