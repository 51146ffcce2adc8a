// The built parts as the merge reads them, and the finish step of a
// split-merge survey (see survey_merge.h).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/csv.h"
#include "io/image_io.h"
#include "pipeline/survey_internal.h"
#include "pipeline/survey_merge.h"

namespace evortho {
namespace fs = std::filesystem;

namespace survey_internal {

std::vector<BuiltPart> ReadBuiltParts(const SurveyPlan& plan, const std::string& plan_dir) {
  std::vector<BuiltPart> out;
  const PlanGrid& g = plan.grid;
  for (const PlanPart& pp : plan.parts) {
    const std::string dir = PlanPartDir(plan_dir, pp.index);
    if (!fs::exists(dir + "/part.json"))
      throw Error(Str() << "part " << pp.index << " is not built (run evortho build-part "
                        << plan_dir << " " << pp.index << ")",
                  dir + "/part.json");
    BuiltPart p;
    p.index = pp.index;
    p.mosaic_path = dir + "/mosaic.tif";
    p.raster = std::make_shared<GeoRaster>(GeoRaster::Open(p.mosaic_path));
    const RasterInfo& info = p.raster->info();
    if (info.cv_depth != CV_8U || !info.has_alpha || (info.bands != 4 && info.bands != 2))
      throw Error("the merge needs 8-bit mosaics with alpha (RGBA or gray + alpha)", p.mosaic_path,
                  "bands");
    const double col = (info.geotransform[0] - g.x0_m) / g.resolution_m;
    const double row = (g.y0_m - info.geotransform[3]) / g.resolution_m;
    if (std::abs(col - std::round(col)) > 1e-3 || std::abs(row - std::round(row)) > 1e-3 ||
        std::abs(info.geotransform[1] - g.resolution_m) > 1e-9 * g.resolution_m ||
        (info.epsg != 0 && info.epsg != g.epsg))
      throw Error("the part's mosaic is not on the plan's grid (rebuild the part)", p.mosaic_path,
                  "geotransform");
    p.rect = cv::Rect(static_cast<int>(std::lround(col)), static_cast<int>(std::lround(row)),
                      info.width, info.height);
    p.channels = info.bands - 1;
    if (!out.empty() && p.channels != out.front().channels)
      throw Error("parts have different band counts", p.mosaic_path, "bands");
    out.push_back(std::move(p));
  }
  return out;
}

cv::Mat ReadPartWindow(const BuiltPart& part, const cv::Rect& window) {
  cv::Mat out(window.size(), CV_8UC(part.channels + 1), cv::Scalar::all(0));
  const cv::Rect common = window & part.rect;
  if (common.empty()) return out;
  const cv::Mat pixels = part.raster->Read(common - part.rect.tl());
  pixels.copyTo(out(common - window.tl()));
  return out;
}

}  // namespace survey_internal

using survey_internal::BuiltPart;

bool FinishOptions::Check(std::string* error) const {
  GeoTiffWriterOptions g = geotiff;
  g.tile_size = 512;
  return g.Check(error);
}

std::string FinishSummary::BriefReport() const {
  int registered = 0, images = 0;
  for (const PartReport& p : parts) {
    registered += p.images_registered;
    images += p.num_images;
  }
  return Str() << width << "x" << height << " px (EPSG:" << epsg << "), " << tiles_written
               << " tiles (" << tiles_empty << " empty) from " << parts.size() << " parts ("
               << registered << " of " << images << " part images registered); " << shared_pairs
               << " shared images, centre difference median " << shared_median_h_m
               << " m horizontal, " << shared_median_v_m << " m vertical";
}

namespace {

PartReport ReadPartReport(const std::string& plan_dir, int part) {
  const std::string path = PlanPartDir(plan_dir, part) + "/part.json";
  std::ifstream in(path);
  PartReport r;
  r.index = part;
  try {
    nlohmann::json j;
    in >> j;
    r.num_images = j.at("num_images").get<int>();
    r.images_registered = j.at("images_registered").get<int>();
    r.mode_used = j.at("mode_used").get<std::string>();
    r.seconds = j.at("seconds").get<double>();
    r.peak_rss_bytes = j.at("peak_rss_bytes").get<int64_t>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("not a part summary: ") + e.what(), path);
  }
  return r;
}

// Camera centres of images posed in two parts, compared part against part.
void SharedImageResiduals(const SurveyPlan& plan, const std::string& plan_dir, FinishSummary* s) {
  std::map<std::string, std::vector<Eigen::Vector3d>> centres;
  for (const PlanPart& p : plan.parts) {
    const std::string path = PlanPartDir(plan_dir, p.index) + "/poses.csv";
    if (!fs::exists(path)) continue;
    const CsvTable t = CsvTable::Read(path);
    const int cf = t.Column("file"), ce = t.Column("easting"), cn = t.Column("northing"),
              cu = t.Column("up");
    for (size_t r = 0; r < t.NumRows(); ++r)
      centres[t.GetString(r, cf)].emplace_back(t.GetDouble(r, ce), t.GetDouble(r, cn),
                                               t.GetDouble(r, cu));
  }
  std::vector<double> dh, dv;
  for (const auto& [name, cs] : centres)
    for (size_t a = 0; a < cs.size(); ++a)
      for (size_t b = a + 1; b < cs.size(); ++b) {
        dh.push_back((cs[a] - cs[b]).head<2>().norm());
        dv.push_back(std::abs(cs[a].z() - cs[b].z()));
      }
  s->shared_pairs = static_cast<int>(dh.size());
  s->shared_median_h_m = Median(dh, 0);
  s->shared_median_v_m = Median(dv, 0);
  s->shared_max_h_m = dh.empty() ? 0 : *std::max_element(dh.begin(), dh.end());
  s->shared_max_v_m = dv.empty() ? 0 : *std::max_element(dv.begin(), dv.end());
}

void WriteSurveyJson(const FinishSummary& s, const std::string& path) {
  nlohmann::json parts = nlohmann::json::array();
  for (const PartReport& p : s.parts)
    parts.push_back({{"index", p.index},
                     {"num_images", p.num_images},
                     {"images_registered", p.images_registered},
                     {"mode_used", p.mode_used},
                     {"seconds", p.seconds},
                     {"peak_rss_bytes", p.peak_rss_bytes}});
  const nlohmann::json j = {{"output", s.output_path},
                            {"width_px", s.width},
                            {"height_px", s.height},
                            {"epsg", s.epsg},
                            {"tiles_written", s.tiles_written},
                            {"tiles_empty", s.tiles_empty},
                            {"parts", parts},
                            {"shared_images",
                             {{"pairs", s.shared_pairs},
                              {"median_horizontal_m", s.shared_median_h_m},
                              {"max_horizontal_m", s.shared_max_h_m},
                              {"median_vertical_m", s.shared_median_v_m},
                              {"max_vertical_m", s.shared_max_v_m}}}};
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

}  // namespace

FinishSummary FinishSurvey(const FinishOptions& options, const std::string& plan_dir,
                           const std::string& output_path) {
  Timer timer;
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "finish options");
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  const PlanGrid& g = plan.grid;
  FinishSummary s;
  s.output_path = output_path;
  s.width = g.width_px;
  s.height = g.height_px;
  s.epsg = g.epsg;
  // Every tile merged, and the band count of the merged tiles.
  int bands = 0;
  for (int t = 0; t < g.num_tiles(); ++t) {
    if (fs::exists(PlanTilePath(plan_dir, t))) {
      if (bands == 0) bands = ReadRasterInfo(PlanTilePath(plan_dir, t)).bands;
    } else if (!fs::exists(PlanTileEmptyPath(plan_dir, t))) {
      throw Error(Str() << "tile " << t << " is not merged (run evortho merge-tile " << plan_dir
                        << " " << t << ")",
                  PlanTilePath(plan_dir, t));
    }
  }
  if (bands == 0) throw Error("every tile is empty: nothing to write", plan_dir + "/tiles");
  GeoTiffWriterOptions go = options.geotiff;
  go.tile_size = g.tile_size_px;
  go.alpha = true;
  const GeoTransform gt = {g.x0_m, g.resolution_m, 0, g.y0_m, 0, -g.resolution_m};
  GeoTiffWriter writer(output_path, g.width_px, g.height_px, bands, CV_8U, gt, CrsFromEpsg(g.epsg),
                       go);
  for (int t = 0; t < g.num_tiles(); ++t) {
    if (!fs::exists(PlanTilePath(plan_dir, t))) {
      ++s.tiles_empty;
      continue;
    }
    const GeoRaster tile = GeoRaster::Open(PlanTilePath(plan_dir, t));
    if (tile.info().bands != bands)
      throw Error("merged tiles have different band counts", PlanTilePath(plan_dir, t), "bands");
    writer.Write((t % g.tiles_x()) * g.tile_size_px, (t / g.tiles_x()) * g.tile_size_px,
                 tile.ReadAll());
    ++s.tiles_written;
  }
  writer.Close();
  for (const PlanPart& p : plan.parts) s.parts.push_back(ReadPartReport(plan_dir, p.index));
  SharedImageResiduals(plan, plan_dir, &s);
  s.survey_json_path = plan_dir + "/survey.json";
  s.seconds = timer.ElapsedSeconds();
  WriteSurveyJson(s, s.survey_json_path);
  LogInfo("finish", s.BriefReport());
  return s;
}

}  // namespace evortho
