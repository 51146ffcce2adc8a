#include "eval/pose_files.h"

#include <cmath>

#include "core/error.h"
#include "io/frames_folder.h"

namespace evortho {
namespace {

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
    per.push_back({{"file", e.name},
                   {"centre_m", e.centre_m},
                   {"horizontal_m", e.horizontal_m},
                   {"height_error_m", e.vertical_m},
                   {"rotation_deg", e.rotation_deg}});
  return j;
}

}  // namespace

// "absolute" (no fit) always; "after_similarity" only when aligned.
nlohmann::json PoseEvalJson(const PoseEvalSummary& s) {
  nlohmann::json j;
  j["images"] = s.num_images;
  j["compared"] = s.num_compared;
  j["missing"] = s.missing;
  j["absolute"] = StatsJson(s.absolute);
  j["absolute"]["layout_scale"] = Num(s.layout_scale);
  j["absolute"]["layout_scale_ppm"] = Num(s.layout_scale_ppm);
  if (s.above_ground.measured) {
    const AboveGroundStats& a = s.above_ground;
    j["absolute"]["above_ground"] = {{"bias_m", a.bias_m},
                                     {"rmse_m", a.rmse_m},
                                     {"max_m", a.max_m},
                                     {"ratio", Num(a.scale)},
                                     {"ratio_ppm", Num((a.scale - 1) * 1e6)},
                                     {"ground_error_m", a.ground_error_m}};
  }
  j["similarity"] = s.aligned;
  if (s.aligned) {
    nlohmann::json& a = j["after_similarity"] = StatsJson(s.after_similarity);
    a["alignment_scale"] = s.alignment_scale;
    a["alignment_translation_m"] = {s.alignment_translation.x(), s.alignment_translation.y(),
                                    s.alignment_translation.z()};
  }
  return j;
}

bool PoseFilesOptions::Check(std::string* error) const {
  if (!GroundHeightPairValid(estimated_ground_alt_m, true_ground_alt_m)) {
    if (error) *error = "give both ground heights (--ground-alt and --true-ground-alt) or neither";
    return false;
  }
  return eval.Check(error);
}

PoseFilesSummary EvaluatePoseFiles(const PoseFilesOptions& options, const std::string& frames_dir,
                                   const std::string& estimated_path,
                                   const std::string& truth_path) {
  std::string why;
  if (!options.Check(&why)) throw Error("invalid pose evaluation options: " + why);
  FramesFolderOptions ff;
  ff.camera_path = options.camera_path;
  ff.gnss_path = options.gnss_path;
  ff.verify_pixels = false;
  Scene base = LoadFramesFolder(frames_dir, ff);
  for (Image& im : base.images) im.pose_source = PoseSource::kNone;
  PoseFilesSummary summary;
  summary.num_images = static_cast<int>(base.images.size());
  Scene estimated = base, truth = base;
  ReadPosesOptions est_options;
  summary.estimated = ReadPoses(est_options, estimated_path, &estimated);
  ReadPosesOptions truth_options;
  truth_options.sensor = options.truth_sensor;
  summary.truth = ReadPoses(truth_options, truth_path, &truth);
  PoseEvalOptions eval = options.eval;
  if (!std::isnan(options.estimated_ground_alt_m)) {
    eval.estimated_ground_up_m = options.estimated_ground_alt_m - base.site.origin().alt_m;
    eval.true_ground_up_m = options.true_ground_alt_m - base.site.origin().alt_m;
  }
  try {
    summary.eval = EvaluatePoses(eval, estimated, truth);
  } catch (const Cancelled&) {
    throw;
  } catch (const Error& e) {
    // Name the two inputs: EvaluatePoses only sees scenes.
    throw Error(e.message(), estimated_path + " vs " + truth_path,
                options.truth_sensor.empty() ? "" : "--sensor " + options.truth_sensor);
  }
  return summary;
}

}  // namespace evortho
