// evortho eval-poses FRAMES --estimated POSES --truth TRUTH: camera centre and
// rotation errors of a build's poses (WORK/poses.csv) against known poses
// (the simulator's truth/poses.csv, an RTK/INS log), absolute or after a
// similarity alignment.
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "io/frames_folder.h"
#include "io/image_io.h"
#include "sfm/model_io.h"
#include "sfm/pose_evaluation.h"
#include "tools/commands.h"

namespace evortho::tools {
namespace {

struct EvalPosesArgs {
  std::string frames;
  std::string estimated;
  std::string truth;
  std::string sensor;
  std::string camera;
  std::string gnss;
  std::string json_path;
  bool similarity = false;
};

int Run(const EvalPosesArgs& a) {
  FramesFolderOptions ff;
  ff.camera_path = a.camera;
  ff.gnss_path = a.gnss;
  ff.verify_pixels = false;
  Scene base = LoadFramesFolder(a.frames, ff);
  for (Image& im : base.images) im.pose_source = PoseSource::kNone;
  Scene estimated = base, truth = base;
  ReadPosesOptions est_options;
  const ReadPosesSummary es = ReadPoses(est_options, a.estimated, &estimated);
  ReadPosesOptions truth_options;
  truth_options.sensor = a.sensor;
  const ReadPosesSummary ts = ReadPoses(truth_options, a.truth, &truth);
  PoseEvalOptions options;
  options.align_similarity = a.similarity;
  PoseEvalSummary s;
  try {
    s = EvaluatePoses(options, estimated, truth);
  } catch (const Cancelled&) {
    throw;
  } catch (const Error& e) {
    // Name the two inputs: the library only sees scenes.
    throw Error(e.message(), a.estimated + " vs " + a.truth,
                a.sensor.empty() ? "" : "--sensor " + a.sensor);
  }
  std::cout << "estimated: " << es.num_matched << "/" << base.images.size() << " images from "
            << a.estimated << "\ntruth:     " << ts.num_matched << "/" << base.images.size()
            << " images from " << a.truth << (ts.by_time ? " (by time)" : "") << "\n"
            << s.BriefReport() << "\n";
  if (a.similarity)
    std::cout << "similarity: scale " << s.scale << ", translation " << s.translation.transpose()
              << " m\n";
  if (!a.json_path.empty()) {
    nlohmann::json j;
    j["images"] = s.num_images;
    j["compared"] = s.num_compared;
    j["similarity"] = a.similarity;
    j["scale"] = s.scale;
    j["centre_rmse_m"] = s.centre_rmse_m;
    j["centre_median_m"] = s.centre_median_m;
    j["centre_max_m"] = s.centre_max_m;
    j["horizontal_rmse_m"] = s.horizontal_rmse_m;
    j["vertical_rmse_m"] = s.vertical_rmse_m;
    j["rotation_median_deg"] = s.rotation_median_deg;
    j["rotation_p90_deg"] = s.rotation_p90_deg;
    j["rotation_max_deg"] = s.rotation_max_deg;
    j["missing"] = s.missing;
    auto& per = j["per_image"] = nlohmann::json::array();
    for (const PoseError& e : s.per_image)
      per.push_back({{"file", e.name}, {"centre_m", e.centre_m}, {"horizontal_m", e.horizontal_m},
                     {"vertical_m", e.vertical_m}, {"rotation_deg", e.rotation_deg}});
    WriteTextFileAtomic(a.json_path, j.dump(2) + "\n");
  }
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
  app->add_option("--sensor", a->sensor,
                  "rows of this sensor in the truth file (simulator: events = cam0, rgb = cam1)");
  app->add_option("--camera", a->camera, "Kalibr camchain (default: camera.yaml in the folder)");
  app->add_option("--gnss", a->gnss, "GNSS file (default: geo.csv/geo.txt in the folder, EXIF)");
  app->add_flag("--similarity", a->similarity,
                "align the estimated centres to the truth by a similarity first");
  app->add_option("--json", a->json_path, "write the figures and per-image errors as JSON");
  cmd.run = [a]() { return Run(*a); };
  return cmd;
}

}  // namespace evortho::tools
