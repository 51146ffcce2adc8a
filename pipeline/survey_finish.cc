// The built parts as the merge reads them, and the finish step of a
// split-merge survey (see survey_merge.h).
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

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

namespace {

// The part's extent on the plan grid from its part.json.
cv::Rect PartRectFromJson(const SurveyPlan& plan, const std::string& path) {
  std::ifstream in(path);
  try {
    nlohmann::json j;
    in >> j;
    const int ts = plan.grid.tile_size_px;
    return cv::Rect(j.at("tile_x0").get<int>() * ts, j.at("tile_y0").get<int>() * ts,
                    j.at("width_px").get<int>(), j.at("height_px").get<int>());
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("not a part summary: ") + e.what(), path);
  }
}

// Plan-grid pixel centre (col, row) <-> UTM (m).
Eigen::Vector2d PixelToUtm(const PlanGrid& g, double col, double row) {
  return {g.x0_m + (col + 0.5) * g.resolution_m, g.y0_m - (row + 0.5) * g.resolution_m};
}
cv::Point2d UtmToPixel(const PlanGrid& g, const Eigen::Vector2d& x) {
  return {(x.x() - g.x0_m) / g.resolution_m - 0.5, (g.y0_m - x.y()) / g.resolution_m - 0.5};
}

// Fills the alignment fields of `p` from its transform.
void SetAlignment(const PlanGrid& g, const PartTransform& t, BuiltPart* p) {
  p->to_common = t;
  const cv::Rect& r = p->rect;
  double moved_px = 0;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d c :
       {cv::Point2d(r.x, r.y), cv::Point2d(r.x + r.width, r.y), cv::Point2d(r.x, r.y + r.height),
        cv::Point2d(r.x + r.width, r.y + r.height)}) {
    const cv::Point2d q =
        UtmToPixel(g, t.Apply(PixelToUtm(g, c.x - 0.5, c.y - 0.5))) + cv::Point2d(0.5, 0.5);
    moved_px = std::max(moved_px, cv::norm(q - c));
    x0 = std::min(x0, q.x);
    y0 = std::min(y0, q.y);
    x1 = std::max(x1, q.x);
    y1 = std::max(y1, q.y);
  }
  p->resample = moved_px > kMinResamplePx;
  if (!p->resample) {
    p->common_rect = r;
    return;
  }
  const int cx0 = static_cast<int>(std::floor(x0)) - 1, cy0 = static_cast<int>(std::floor(y0)) - 1;
  p->common_rect = cv::Rect(cx0, cy0, static_cast<int>(std::ceil(x1)) + 1 - cx0,
                            static_cast<int>(std::ceil(y1)) + 1 - cy0);
  // The affine common px -> raster px from three points (S^-1 is affine).
  auto raster_px = [&](double col, double row) {
    return UtmToPixel(g, t.Inverse(PixelToUtm(g, col, row))) - cv::Point2d(r.x, r.y);
  };
  const cv::Point2d o = raster_px(0, 0), ex = raster_px(1, 0) - o, ey = raster_px(0, 1) - o;
  p->common_to_raster_px = cv::Matx23d(ex.x, ey.x, o.x, ex.y, ey.y, o.y);
}

void OpenPartMosaic(const PlanGrid& g, BuiltPart* p) {
  p->raster = std::make_shared<GeoRaster>(GeoRaster::Open(p->mosaic_path));
  const RasterInfo& info = p->raster->info();
  if (info.cv_depth != CV_8U || !info.has_alpha || (info.bands != 4 && info.bands != 2))
    throw Error("the merge needs 8-bit mosaics with alpha (RGBA or gray + alpha)", p->mosaic_path,
                "bands");
  const double col = (info.geotransform[0] - g.x0_m) / g.resolution_m;
  const double row = (g.y0_m - info.geotransform[3]) / g.resolution_m;
  if (std::abs(col - std::round(col)) > 1e-3 || std::abs(row - std::round(row)) > 1e-3 ||
      std::abs(info.geotransform[1] - g.resolution_m) > 1e-9 * g.resolution_m ||
      (info.epsg != 0 && info.epsg != g.epsg))
    throw Error("the part's mosaic is not on the plan's grid (rebuild the part)", p->mosaic_path,
                "geotransform");
  const cv::Rect rect(static_cast<int>(std::lround(col)), static_cast<int>(std::lround(row)),
                      info.width, info.height);
  if (rect != p->rect)
    throw Error("the part's mosaic does not match its part.json (rebuild the part)", p->mosaic_path,
                "geotransform");
  p->channels = info.bands - 1;
}

}  // namespace

std::vector<BuiltPart> ReadBuiltParts(const SurveyPlan& plan, const std::string& plan_dir,
                                      const cv::Rect& window) {
  std::vector<BuiltPart> out;
  const PlanGrid& g = plan.grid;
  for (const PlanPart& pp : plan.parts) {
    const std::string dir = PlanPartDir(plan_dir, pp.index);
    if (!fs::exists(dir + "/part.json"))
      throw Error(Str() << "part " << pp.index << " is not built (run evortho build-part "
                        << plan_dir << " " << pp.index << ")",
                  dir + "/part.json");
  }
  PartAlignment align = ReadOrAlignParts(plan_dir);
  if (align.transforms.size() != plan.parts.size())  // from another plan: solve again
    align = AlignParts(PartAlignOptions(), plan_dir);
  for (const PlanPart& pp : plan.parts) {
    BuiltPart p;
    p.index = pp.index;
    const std::string dir = PlanPartDir(plan_dir, pp.index);
    p.mosaic_path = dir + "/mosaic.tif";
    p.rect = PartRectFromJson(plan, dir + "/part.json");
    SetAlignment(g, align.transforms[pp.index], &p);
    if (!window.empty() && (p.common_rect & window).empty()) continue;
    OpenPartMosaic(g, &p);
    if (!out.empty() && p.channels != out.front().channels)
      throw Error("parts have different band counts", p.mosaic_path, "bands");
    out.push_back(std::move(p));
  }
  return out;
}

namespace {

// The resampled window: premultiplied bilinear interpolation, so no-data
// pixels do not darken the edges.
cv::Mat ReadResampledWindow(const BuiltPart& part, const cv::Rect& window) {
  const int ch = part.channels;
  const cv::Matx23d& m = part.common_to_raster_px;
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const cv::Point2d c :
       {cv::Point2d(window.x, window.y), cv::Point2d(window.x + window.width, window.y),
        cv::Point2d(window.x, window.y + window.height),
        cv::Point2d(window.x + window.width, window.y + window.height)}) {
    const double x = m(0, 0) * c.x + m(0, 1) * c.y + m(0, 2);
    const double y = m(1, 0) * c.x + m(1, 1) * c.y + m(1, 2);
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
  const cv::Rect src_rect =
      cv::Rect(static_cast<int>(std::floor(x0)) - 2, static_cast<int>(std::floor(y0)) - 2,
               static_cast<int>(std::ceil(x1 - x0)) + 5, static_cast<int>(std::ceil(y1 - y0)) + 5) &
      cv::Rect(0, 0, part.rect.width, part.rect.height);
  cv::Mat out(window.size(), CV_8UC(ch + 1), cv::Scalar::all(0));
  if (src_rect.empty()) return out;
  cv::Mat src;
  part.raster->Read(src_rect).convertTo(src, CV_32F);
  for (int r = 0; r < src.rows; ++r) {
    float* p = src.ptr<float>(r);
    for (int c = 0; c < src.cols; ++c, p += ch + 1)
      for (int k = 0; k < ch; ++k) p[k] *= p[ch] / 255.0f;
  }
  // dst (u, v) -> common px (u + window.x, v + window.y) -> raster px - src_rect.tl().
  const cv::Matx23d w(m(0, 0), m(0, 1),
                      m(0, 0) * window.x + m(0, 1) * window.y + m(0, 2) - src_rect.x, m(1, 0),
                      m(1, 1), m(1, 0) * window.x + m(1, 1) * window.y + m(1, 2) - src_rect.y);
  cv::Mat warped;
  cv::warpAffine(src, warped, cv::Mat(w), window.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                 cv::BORDER_CONSTANT, cv::Scalar::all(0));
  for (int r = 0; r < out.rows; ++r) {
    const float* p = warped.ptr<float>(r);
    uchar* o = out.ptr<uchar>(r);
    for (int c = 0; c < out.cols; ++c, p += ch + 1, o += ch + 1) {
      const float a = p[ch];
      if (!(a >= 0.5f)) continue;
      for (int k = 0; k < ch; ++k) o[k] = cv::saturate_cast<uchar>(p[k] * 255.0f / a);
      o[ch] = cv::saturate_cast<uchar>(a);
    }
  }
  return out;
}

}  // namespace

cv::Mat ReadPartWindow(const BuiltPart& part, const cv::Rect& window) {
  if (part.resample) return ReadResampledWindow(part, window);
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
  if (vrt_above_px < 0) {
    if (error) *error = "the VRT size limit must be >= 0 px";
    return false;
  }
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
               << " m horizontal (" << aligned_median_h_m
               << " m after the alignment: " << align_model << "), " << shared_median_v_m
               << " m vertical";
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

// Camera centres of images posed in two parts, compared part against part,
// as built and after the alignment (PLAN/part_align.json, when there).
void SharedImageResiduals(const SurveyPlan& plan, const std::string& plan_dir, FinishSummary* s) {
  std::vector<PartTransform> to_common(plan.parts.size());
  if (fs::exists(plan_dir + "/part_align.json")) {
    const PartAlignment a = ReadOrAlignParts(plan_dir);
    if (a.transforms.size() == plan.parts.size()) {
      to_common = a.transforms;
      s->align_model = PartAlignModelName(a.model);
    }
  }
  struct Centre {
    Eigen::Vector3d built;
    Eigen::Vector2d aligned;
  };
  std::map<std::string, std::vector<Centre>> centres;
  for (const PlanPart& p : plan.parts) {
    const std::string path = PlanPartDir(plan_dir, p.index) + "/poses.csv";
    if (!fs::exists(path)) continue;
    const CsvTable t = CsvTable::Read(path);
    const int cf = t.Column("file"), ce = t.Column("easting"), cn = t.Column("northing"),
              cu = t.Column("up");
    for (size_t r = 0; r < t.NumRows(); ++r) {
      const Eigen::Vector3d c(t.GetDouble(r, ce), t.GetDouble(r, cn), t.GetDouble(r, cu));
      centres[t.GetString(r, cf)].push_back({c, to_common[p.index].Apply(c.head<2>())});
    }
  }
  std::vector<double> dh, dv, da;
  for (const auto& [name, cs] : centres)
    for (size_t a = 0; a < cs.size(); ++a)
      for (size_t b = a + 1; b < cs.size(); ++b) {
        dh.push_back((cs[a].built - cs[b].built).head<2>().norm());
        dv.push_back(std::abs(cs[a].built.z() - cs[b].built.z()));
        da.push_back((cs[a].aligned - cs[b].aligned).norm());
      }
  auto max_of = [](const std::vector<double>& v) {
    return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end());
  };
  s->shared_pairs = static_cast<int>(dh.size());
  s->shared_median_h_m = Median(dh, 0);
  s->shared_median_v_m = Median(dv, 0);
  s->shared_max_h_m = max_of(dh);
  s->shared_max_v_m = max_of(dv);
  s->aligned_median_h_m = Median(da, 0);
  s->aligned_max_h_m = max_of(da);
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
                            {"format", s.vrt ? "vrt" : "geotiff"},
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
                              {"max_vertical_m", s.shared_max_v_m},
                              {"alignment", s.align_model},
                              {"aligned_median_horizontal_m", s.aligned_median_h_m},
                              {"aligned_max_horizontal_m", s.aligned_max_h_m}}}};
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

// Every merged tile copied into one tiled GeoTIFF.
void WriteTiles(const FinishOptions& options, const std::string& plan_dir, const PlanGrid& g,
                int bands, const GeoTransform& gt, FinishSummary* s) {
  GeoTiffWriterOptions go = options.geotiff;
  go.tile_size = g.tile_size_px;
  go.alpha = true;
  GeoTiffWriter writer(s->output_path, g.width_px, g.height_px, bands, CV_8U, gt,
                       CrsFromEpsg(g.epsg), go);
  for (int t = 0; t < g.num_tiles(); ++t) {
    if (!fs::exists(PlanTilePath(plan_dir, t))) {
      ++s->tiles_empty;
      continue;
    }
    const GeoRaster tile = GeoRaster::Open(PlanTilePath(plan_dir, t));
    if (tile.info().bands != bands)
      throw Error("merged tiles have different band counts", PlanTilePath(plan_dir, t), "bands");
    writer.Write((t % g.tiles_x()) * g.tile_size_px, (t / g.tiles_x()) * g.tile_size_px,
                 tile.ReadAll());
    ++s->tiles_written;
  }
  writer.Close();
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
  const GeoTransform gt = {g.x0_m, g.resolution_m, 0, g.y0_m, 0, -g.resolution_m};
  const fs::path out_path(output_path);
  s.vrt = out_path.extension() == ".vrt" ||
          (options.vrt_above_px > 0 &&
           static_cast<int64_t>(g.width_px) * g.height_px > options.vrt_above_px);
  if (s.vrt) {
    s.output_path = fs::path(out_path).replace_extension(".vrt").string();
    std::vector<std::string> tiles;
    for (int t = 0; t < g.num_tiles(); ++t)
      if (fs::exists(PlanTilePath(plan_dir, t))) tiles.push_back(PlanTilePath(plan_dir, t));
    s.tiles_written = static_cast<int>(tiles.size());
    s.tiles_empty = g.num_tiles() - s.tiles_written;
    WriteVrt(s.output_path, tiles, gt, g.width_px, g.height_px);
  } else {
    WriteTiles(options, plan_dir, g, bands, gt, &s);
  }
  for (const PlanPart& p : plan.parts) s.parts.push_back(ReadPartReport(plan_dir, p.index));
  SharedImageResiduals(plan, plan_dir, &s);
  s.survey_json_path = plan_dir + "/survey.json";
  s.seconds = timer.ElapsedSeconds();
  WriteSurveyJson(s, s.survey_json_path);
  LogInfo("finish", s.BriefReport());
  return s;
}

}  // namespace evortho
