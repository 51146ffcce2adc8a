// One part of a split-merge survey (see survey_part.h).
#include "pipeline/survey_part.h"

#include <cmath>
#include <filesystem>
#include <set>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "io/poses_csv.h"
#include "pipeline/survey_plan.h"

namespace evortho {
namespace fs = std::filesystem;

bool SurveyPartOptions::Check(std::string* error) const { return build.Check(error); }

std::string SurveyPartSummary::BriefReport() const {
  return Str() << "part " << part << ": " << build.images_registered << " of " << num_images
               << " images registered (" << build.mode_used << "), " << build.ortho.width << "x"
               << build.ortho.height << " px, " << build.seconds << " s, peak RSS "
               << build.peak_rss_bytes / (1 << 20) << " MB";
}

namespace {

// The folder's scene with only the part's images (all other fields kept:
// the site frame is the whole folder's, as in the plan).
Scene LoadPartScene(const SurveyPlan& plan, const PlanPart& part, const std::string& plan_dir) {
  FramesFolderOptions in;
  in.gnss_path = plan.gnss_path;
  in.camera_path = plan.camera_path;
  in.verify_pixels = false;
  Scene scene = LoadFramesFolder(plan.frames_dir, in);
  const std::set<std::string> wanted(part.images.begin(), part.images.end());
  std::vector<Image> kept;
  for (Image& im : scene.images)
    if (wanted.count(im.name)) kept.push_back(std::move(im));
  if (kept.size() != wanted.size())
    throw Error(Str() << (wanted.size() - kept.size())
                      << " images of the part's list are not in the frames folder "
                      << plan.frames_dir,
                PlanPartDir(plan_dir, part.index) + "/images.txt");
  scene.images = std::move(kept);
  return scene;
}

void WritePartJson(const SurveyPartSummary& s, const SurveyPlan& plan, const std::string& path) {
  const OrthoSummary& o = s.build.ortho;
  const PlanGrid& g = plan.grid;
  const double tile_m = g.tile_size_px * g.resolution_m;
  const nlohmann::json j = {{"part", s.part},
                            {"num_images", s.num_images},
                            {"images_registered", s.build.images_registered},
                            {"mode_used", s.build.mode_used},
                            {"sfm_rmse_px", s.build.sfm.rmse_px},
                            {"gnss_rms_h_m", s.build.sfm.gnss_rms_h_m},
                            {"gnss_rms_v_m", s.build.sfm.gnss_rms_v_m},
                            {"num_points", s.build.sfm.num_points},
                            {"mosaic", "mosaic.tif"},
                            {"poses", "poses.csv"},
                            {"width_px", o.width},
                            {"height_px", o.height},
                            {"tile_x0", std::lround((o.geotransform[0] - g.x0_m) / tile_m)},
                            {"tile_y0", std::lround((g.y0_m - o.geotransform[3]) / tile_m)},
                            {"seconds", s.build.seconds},
                            {"peak_rss_bytes", s.build.peak_rss_bytes}};
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

}  // namespace

SurveyPartSummary BuildSurveyPart(const SurveyPartOptions& options, const std::string& plan_dir,
                                  int part) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "build-part options");
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  if (part < 0 || part >= static_cast<int>(plan.parts.size()))
    throw Error(
        Str() << "part " << part << " is not in the plan (0.." << plan.parts.size() - 1 << ")",
        plan_dir + "/plan.json", "parts");
  const PlanPart& pp = plan.parts[part];
  const std::string dir = PlanPartDir(plan_dir, part);
  fs::create_directories(dir);
  // part.json marks a finished part: gone while it is rebuilt, and with it
  // what was solved from the old part (alignment, gains).
  fs::remove(dir + "/part.json");
  std::error_code ec;
  fs::remove(plan_dir + "/part_align.json", ec);
  fs::remove(plan_dir + "/part_gains.json", ec);

  Scene scene = LoadPartScene(plan, pp, plan_dir);
  BuildOptions o = options.build;
  o.input.gnss_path = plan.gnss_path;
  o.input.camera_path = plan.camera_path;
  o.work_dir = dir + "/work";
  o.ortho.tile_size = plan.grid.tile_size_px;
  o.ortho.resolution_m = plan.grid.resolution_m;
  ImposedGrid& ig = o.ortho.imposed_grid;
  ig.epsg = plan.grid.epsg;
  ig.x0_m = plan.grid.x0_m;
  ig.y0_m = plan.grid.y0_m;
  ig.resolution_m = plan.grid.resolution_m;
  ig.width_px = plan.grid.width_px;
  ig.height_px = plan.grid.height_px;

  SurveyPartSummary s;
  s.part = part;
  s.num_images = static_cast<int>(scene.images.size());
  s.mosaic_path = dir + "/mosaic.tif";
  s.poses_path = dir + "/poses.csv";
  s.part_json_path = dir + "/part.json";
  Scene final_scene;
  s.build = BuildMosaicFromScene(o, std::move(scene), s.mosaic_path, &final_scene);
  WritePosesCsv(final_scene, s.poses_path);
  WritePartJson(s, plan, s.part_json_path);
  LogInfo("build-part", s.BriefReport());
  return s;
}

}  // namespace evortho
