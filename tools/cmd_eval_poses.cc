// evortho eval-poses FRAMES --estimated POSES --truth TRUTH: camera centre and
// rotation errors of a build's poses (WORK/poses.csv) against known poses
// (the simulator's truth/poses.csv, an RTK/INS log): absolute errors and the
// layout scale always, with --similarity also after a similarity alignment.
#include <cmath>
#include <iostream>
#include <memory>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "io/frames_folder.h"
#include "io/image_io.h"
#include "io/poses_csv.h"
#include "eval/pose_evaluation.h"
#include "io/output_paths.h"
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

nlohmann::json Num(double v) {
  return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

nlohmann::json StatsJson(const PoseErrorStats& st) {
  nlohmann::json j = {{"centre_rmse_m", st.centre_rmse_m},
                      {"centre_median_m", st.centre_median_m},
                      {"centre_max_m", st.centre_max_m},
                      {"horizontal_rmse_m", st.horizontal_rmse_m},
                      {"horizontal_median_m", st.horizontal_median_m},
                      {"horizontal_max_m", st.horizontal_max_m},
                      {"vertical_rmse_m", st.vertical_rmse_m},
                      {"vertical_median_m", st.vertical_median_m},
                      {"vertical_max_m", st.vertical_max_m},
                      {"height_bias_m", st.height_bias_m},
                      {"rotation_median_deg", st.rotation_median_deg},
                      {"rotation_p90_deg", st.rotation_p90_deg},
                      {"rotation_max_deg", st.rotation_max_deg}};
  auto& per = j["per_image"] = nlohmann::json::array();
  for (const PoseError& e : st.per_image)
    per.push_back({{"file", e.name}, {"centre_m", e.centre_m}, {"horizontal_m", e.horizontal_m},
                   {"height_error_m", e.vertical_m}, {"rotation_deg", e.rotation_deg}});
  return j;
}

// "absolute" (no fit) always; "after_similarity" only with --similarity.
nlohmann::json PoseEvalJson(const PoseEvalSummary& s) {
  nlohmann::json j;
  j["images"] = s.num_images;
  j["compared"] = s.num_compared;
  j["missing"] = s.missing;
  j["absolute"] = StatsJson(s.absolute);
  j["absolute"]["layout_scale"] = Num(s.layout_scale);
  j["absolute"]["layout_scale_ppm"] = Num(s.layout_scale_ppm);
  j["similarity"] = s.aligned;
  if (s.aligned) {
    nlohmann::json& a = j["after_similarity"] = StatsJson(s.after_similarity);
    a["alignment_scale"] = s.alignment_scale;
    a["alignment_translation_m"] = {s.alignment_translation.x(), s.alignment_translation.y(),
                                    s.alignment_translation.z()};
  }
  return j;
}

int Run(const EvalPosesArgs& a) {
  OutputPathOptions po;
  po.input_files = {a.estimated, a.truth, a.camera, a.gnss};
  po.input_folders = {a.frames};
  po.allow_inside_input_folder = true;  // a JSON there is not read back as an image
  if (!a.json_path.empty()) CheckOutputFile(a.json_path, "--json", po);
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
  if (!a.json_path.empty()) WriteTextFileAtomic(a.json_path, PoseEvalJson(s).dump(2) + "\n");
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
                "also report the errors after aligning the estimated centres to the truth by "
                "a similarity (removes scale and height errors; the absolute figures come "
                "first)");
  app->add_option("--json", a->json_path, "write the figures and per-image errors as JSON");
  cmd.run = [a]() { return Run(*a); };
  return cmd;
}

}  // namespace evortho::tools
