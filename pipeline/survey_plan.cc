// Split-merge survey plan (see survey_plan.h).
#include "pipeline/survey_plan.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/image_io.h"
#include "ortho/orthomosaic.h"
#include "sfm/direct_georeferencing.h"

namespace evortho {
namespace fs = std::filesystem;
namespace {
constexpr const char* kStage = "plan";
constexpr double kInf = std::numeric_limits<double>::infinity();

// Distance (m) of a point to a rectangle (0 inside); infinite sides allowed.
double DistanceToBox(const std::array<double, 2>& p, const std::array<double, 4>& box) {
  const double dx = std::max({box[0] - p[0], 0.0, p[0] - box[2]});
  const double dy = std::max({box[1] - p[1], 0.0, p[1] - box[3]});
  return std::hypot(dx, dy);
}

// Recursive quantile cuts (survey_plan.h): `idx` gets `k` parts inside `box`.
void SplitInto(const std::vector<std::array<double, 2>>& pos, const std::vector<std::string>& names,
               std::vector<int> idx, const std::array<double, 4>& box, int k, SplitResult* out) {
  if (k <= 1 || idx.size() <= 1) {
    std::sort(idx.begin(), idx.end());
    out->cores.push_back(box);
    out->members.push_back(idx);
    return;
  }
  double lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
  for (int i : idx)
    for (int a = 0; a < 2; ++a) {
      lo[a] = std::min(lo[a], pos[i][a]);
      hi[a] = std::max(hi[a], pos[i][a]);
    }
  const int axis = hi[0] - lo[0] >= hi[1] - lo[1] ? 0 : 1;
  std::sort(idx.begin(), idx.end(), [&](int a, int b) {
    if (pos[a][axis] != pos[b][axis]) return pos[a][axis] < pos[b][axis];
    return names[a] < names[b];
  });
  const int k1 = k / 2;
  const size_t n1 = std::clamp<size_t>(idx.size() * k1 / k, 1, idx.size() - 1);
  const double cut = 0.5 * (pos[idx[n1 - 1]][axis] + pos[idx[n1]][axis]);
  std::array<double, 4> left = box, right = box;
  left[axis + 2] = cut;
  right[axis] = cut;
  SplitInto(pos, names, std::vector<int>(idx.begin(), idx.begin() + n1), left, k1, out);
  SplitInto(pos, names, std::vector<int>(idx.begin() + n1, idx.end()), right, k - k1, out);
}

// Footprint corners of a posed image on the ground plane (ENU), at most
// four flying heights from the nadir point (as the ortho clips them).
std::vector<Eigen::Vector3d> GroundCorners(const Camera& cam, const Rigid3d& cam_from_world,
                                           double ground_up_m) {
  const Rigid3d world_from_cam = cam_from_world.Inverse();
  const Eigen::Vector3d c = world_from_cam.translation;
  const double height = c.z() - ground_up_m;
  std::vector<Eigen::Vector3d> out;
  if (!(height > 0)) return out;
  const double w = cam.width - 1, h = cam.height - 1;
  for (const Eigen::Vector2d& px : {Eigen::Vector2d(0, 0), Eigen::Vector2d(w, 0),
                                    Eigen::Vector2d(w, h), Eigen::Vector2d(0, h)}) {
    const Eigen::Vector3d ray = world_from_cam.rotation * cam.CamFromImg(px);
    if (!(ray.z() < -1e-9)) return {};
    Eigen::Vector3d p = c + (ground_up_m - c.z()) / ray.z() * ray;
    Eigen::Vector2d d = p.head<2>() - c.head<2>();
    if (d.norm() > 4 * height) p.head<2>() = c.head<2>() + d.normalized() * 4 * height;
    out.push_back(p);
  }
  return out;
}

struct Footprints {
  double footprint_m = 0;  // median long side
  double gsd_m = 0;        // median
  Eigen::Vector2d lo_utm = Eigen::Vector2d::Constant(kInf);
  Eigen::Vector2d hi_utm = Eigen::Vector2d::Constant(-kInf);
};

// Direct georeferencing of the whole folder: footprint size, GSD, extent.
Footprints MeasureFootprints(Scene* scene, const std::string& frames_dir) {
  DirectGeoreference(DirectGeorefOptions(), scene);
  const double ground = scene->ground_up_m.value_or(0.0);
  Footprints f;
  std::vector<double> sizes, gsds;
  for (const Image& im : scene->images) {
    const auto cam = scene->cameras.find(im.camera_id);
    if (!im.HasPose() || cam == scene->cameras.end()) continue;
    const auto corners = GroundCorners(cam->second, im.cam_from_world, ground);
    if (corners.size() != 4) continue;
    sizes.push_back(std::max((corners[1] - corners[0]).norm(), (corners[2] - corners[1]).norm()));
    const double gsd = GroundSampleDistance(cam->second, im.cam_from_world, ground);
    if (std::isfinite(gsd)) gsds.push_back(gsd);
    for (const auto& p : corners) {
      const Eigen::Vector2d u = scene->site.UtmFromEnu(p).head<2>();
      f.lo_utm = f.lo_utm.cwiseMin(u);
      f.hi_utm = f.hi_utm.cwiseMax(u);
    }
  }
  if (sizes.empty())
    throw Error("no image has a footprint on the ground (direct georeferencing)", frames_dir);
  f.footprint_m = Median(sizes, 0);
  f.gsd_m = Median(gsds, 0);
  return f;
}

nlohmann::json BoxJson(const std::array<double, 4>& b) {
  nlohmann::json j = nlohmann::json::array();
  for (double v : b) j.push_back(std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr));
  return j;
}

}  // namespace

bool SurveyPlanOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if ((max_images_per_part > 0) == (num_parts > 0))
    return fail(
        "give either a part size (--max-images) or a number of parts (--parts), not both or "
        "none");
  if (max_images_per_part < 0 || num_parts < 0) return fail("part counts must be >= 0");
  if (max_images_per_part > 0 && max_images_per_part < 2) return fail("max images must be >= 2");
  if (!std::isfinite(overlap_m) || overlap_m > 1e5)
    return fail("overlap must be finite, <= 100 km");
  if (!std::isfinite(resolution_m) || resolution_m > 100 ||
      (resolution_m > 0 && resolution_m < 1e-4))
    return fail("resolution must be in [0.1 mm, 100 m] (or <= 0 for auto)");
  if (tile_size_px < 64 || tile_size_px % 16 != 0 || tile_size_px > 4096)
    return fail("tile size must be a multiple of 16 in [64, 4096]");
  if (!std::isfinite(extent_margin_m) || extent_margin_m > 1e5)
    return fail("extent margin must be finite, <= 100 km");
  if (picture_max_px < 0 || picture_max_px > 16384)
    return fail("the plan picture size must be in [0, 16384] px");
  return true;
}

std::string SurveyPlanSummary::BriefReport() const {
  const PlanGrid& g = plan.grid;
  return Str() << plan.num_images << " images in " << plan.parts.size() << " parts (largest "
               << max_part_images << " images, overlap " << plan.overlap_m << " m, footprint "
               << plan.footprint_m << " m); grid " << g.width_px << "x" << g.height_px << " px at "
               << g.resolution_m << " m/px, EPSG:" << g.epsg << ", " << g.num_tiles()
               << " tiles of " << g.tile_size_px << " px";
}

SplitResult SplitPositions(const std::vector<std::array<double, 2>>& positions_m,
                           const std::vector<std::string>& names, int num_parts, double overlap_m) {
  SplitResult r;
  std::vector<int> all(positions_m.size());
  std::iota(all.begin(), all.end(), 0);
  SplitInto(positions_m, names, all, {-kInf, -kInf, kInf, kInf}, num_parts, &r);
  for (size_t k = 0; k < r.cores.size(); ++k) {
    r.num_core.push_back(static_cast<int>(r.members[k].size()));
    std::vector<int> m;
    for (size_t i = 0; i < positions_m.size(); ++i)
      if (DistanceToBox(positions_m[i], r.cores[k]) <= overlap_m) m.push_back(static_cast<int>(i));
    // Core images always (a position on the cut is in both).
    std::vector<int> merged;
    std::set_union(m.begin(), m.end(), r.members[k].begin(), r.members[k].end(),
                   std::back_inserter(merged));
    r.members[k] = merged;
  }
  return r;
}

namespace {

// The split for the options: exactly num_parts, or the fewest parts of at
// most max_images_per_part images each (overlap included).
SplitResult ChooseSplit(const SurveyPlanOptions& options,
                        const std::vector<std::array<double, 2>>& pos,
                        const std::vector<std::string>& names, double overlap_m,
                        const std::string& frames_dir) {
  const int n = static_cast<int>(pos.size());
  if (options.num_parts > 0) {
    if (options.num_parts > n)
      throw Error(Str() << "only " << n << " images with a GNSS position for " << options.num_parts
                        << " parts",
                  frames_dir, "--parts");
    return SplitPositions(pos, names, options.num_parts, overlap_m);
  }
  const int limit = options.max_images_per_part;
  for (int k = std::max(1, (n + limit - 1) / limit); k <= n; ++k) {
    SplitResult r = SplitPositions(pos, names, k, overlap_m);
    size_t largest = 0;
    for (const auto& m : r.members) largest = std::max(largest, m.size());
    if (static_cast<int>(largest) <= limit) return r;
  }
  throw Error(Str() << "no split keeps parts within " << limit << " images with an overlap of "
                    << overlap_m << " m: raise --max-images or lower --overlap-m",
              frames_dir, "--max-images");
}

}  // namespace

SurveyPlanSummary PlanSurvey(const SurveyPlanOptions& options, const std::string& frames_dir,
                             const std::string& plan_dir) {
  Timer timer;
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "plan options");
  FramesFolderOptions in = options.input;
  in.verify_pixels = false;  // the parts decode them
  Scene scene = LoadFramesFolder(frames_dir, in);
  std::vector<std::array<double, 2>> pos;
  std::vector<std::string> names;
  for (const Image& im : scene.images) {
    if (!im.prior.valid) continue;
    const Eigen::Vector3d u = scene.site.UtmFromEnu(im.prior.position_in_world);
    pos.push_back({u.x(), u.y()});
    names.push_back(im.name);
  }
  if (pos.empty()) throw Error("no image has a GNSS position", frames_dir, "GNSS");
  const Footprints fp = MeasureFootprints(&scene, frames_dir);

  SurveyPlanSummary summary;
  SurveyPlan& plan = summary.plan;
  plan.frames_dir = fs::absolute(frames_dir).lexically_normal().string();
  plan.gnss_path =
      options.input.gnss_path.empty() ? "" : fs::absolute(options.input.gnss_path).string();
  plan.camera_path =
      options.input.camera_path.empty() ? "" : fs::absolute(options.input.camera_path).string();
  plan.footprint_m = fp.footprint_m;
  plan.overlap_m = options.overlap_m > 0 ? options.overlap_m : fp.footprint_m;
  plan.num_images = static_cast<int>(pos.size());
  summary.median_gsd_m = fp.gsd_m;

  // The grid: the footprints' union plus a margin, snapped to the cell.
  PlanGrid& g = plan.grid;
  g.epsg = scene.site.utm().Epsg();
  g.tile_size_px = options.tile_size_px;
  g.resolution_m = options.resolution_m > 0 ? options.resolution_m : fp.gsd_m;
  if (!(g.resolution_m > 0)) throw Error("resolution auto: no GSD could be computed", frames_dir);
  const double margin =
      options.extent_margin_m >= 0 ? options.extent_margin_m : 0.1 * fp.footprint_m;
  const double res = g.resolution_m;
  g.x0_m = std::floor((fp.lo_utm.x() - margin) / res) * res;
  g.y0_m = std::ceil((fp.hi_utm.y() + margin) / res) * res;
  const double w = std::ceil((fp.hi_utm.x() + margin - g.x0_m) / res);
  const double h = std::ceil((g.y0_m - (fp.lo_utm.y() - margin)) / res);
  if (w * h > 4e10 || w > 2e6 || h > 2e6)
    throw Error(Str() << "the grid would be " << w << "x" << h << " px: check the resolution",
                frames_dir, "--resolution");
  g.width_px = std::max(1, static_cast<int>(w));
  g.height_px = std::max(1, static_cast<int>(h));

  const SplitResult split = ChooseSplit(options, pos, names, plan.overlap_m, frames_dir);
  for (size_t k = 0; k < split.cores.size(); ++k) {
    PlanPart p;
    p.index = static_cast<int>(k);
    p.core_m = split.cores[k];
    p.num_core_images = split.num_core[k];
    for (int i : split.members[k]) p.images.push_back(names[i]);
    std::sort(p.images.begin(), p.images.end());
    summary.max_part_images = std::max(summary.max_part_images, static_cast<int>(p.images.size()));
    plan.parts.push_back(std::move(p));
  }
  WriteSurveyPlan(plan, plan_dir);
  summary.plan_path = plan_dir + "/plan.json";
  if (options.picture_max_px > 0) {
    summary.picture_path = plan_dir + "/plan.png";
    WriteImageAtomic(summary.picture_path,
                     DrawSurveyPlan(plan, pos, names, options.picture_max_px));
  }
  summary.seconds = timer.ElapsedSeconds();
  LogInfo(kStage, summary.BriefReport());
  return summary;
}

std::string PlanPartDir(const std::string& plan_dir, int part) {
  return plan_dir + "/parts/" + std::to_string(part);
}
std::string PlanTilePath(const std::string& plan_dir, int tile) {
  return plan_dir + "/tiles/" + std::to_string(tile) + ".tif";
}
std::string PlanTileEmptyPath(const std::string& plan_dir, int tile) {
  return plan_dir + "/tiles/" + std::to_string(tile) + ".empty";
}

void WriteSurveyPlan(const SurveyPlan& plan, const std::string& plan_dir) {
  const PlanGrid& g = plan.grid;
  nlohmann::json parts = nlohmann::json::array();
  for (const PlanPart& p : plan.parts)
    parts.push_back({{"index", p.index},
                     {"core_m", BoxJson(p.core_m)},
                     {"num_core_images", p.num_core_images},
                     {"num_images", p.images.size()},
                     {"images", "parts/" + std::to_string(p.index) + "/images.txt"}});
  const nlohmann::json j = {{"format", "evortho-plan"},
                            {"version", SurveyPlan::kFormatVersion},
                            {"frames_dir", plan.frames_dir},
                            {"gnss_path", plan.gnss_path},
                            {"camera_path", plan.camera_path},
                            {"num_images", plan.num_images},
                            {"footprint_m", plan.footprint_m},
                            {"overlap_m", plan.overlap_m},
                            {"grid",
                             {{"epsg", g.epsg},
                              {"x0_m", g.x0_m},
                              {"y0_m", g.y0_m},
                              {"resolution_m", g.resolution_m},
                              {"width_px", g.width_px},
                              {"height_px", g.height_px},
                              {"tile_size_px", g.tile_size_px},
                              {"tiles_x", g.tiles_x()},
                              {"tiles_y", g.tiles_y()}}},
                            {"parts", parts}};
  const std::string text = j.dump(1) + "\n";
  const std::string path = plan_dir + "/plan.json";
  // A different plan makes what the steps wrote for the old one stale.
  std::error_code ec;
  if (fs::exists(path)) {
    std::ifstream old(path);
    std::stringstream ss;
    ss << old.rdbuf();
    if (ss.str() != text)
      for (const char* sub : {"parts", "tiles", "slurm", "part_gains.json", "part_align.json",
                              "survey.json", "plan.png"})
        fs::remove_all(plan_dir + "/" + sub, ec);
  }
  fs::create_directories(plan_dir);
  for (const PlanPart& p : plan.parts) {
    fs::create_directories(PlanPartDir(plan_dir, p.index));
    std::string list;
    for (const std::string& name : p.images) list += name + "\n";
    WriteTextFileAtomic(PlanPartDir(plan_dir, p.index) + "/images.txt", list);
  }
  WriteTextFileAtomic(path, text);
}

namespace {

template <typename T>
T Field(const nlohmann::json& j, const char* key, const std::string& path,
        const std::string& where) {
  const std::string field = where.empty() ? key : where + "." + key;
  if (!j.is_object() || !j.contains(key)) throw Error("missing field", path, field);
  try {
    return j.at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error("wrong type", path, field);
  }
}

std::vector<std::string> ReadImageList(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot read the part's image list", path);
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(line);
  return out;
}

}  // namespace

SurveyPlan ReadSurveyPlan(const std::string& plan_dir) {
  const std::string path = plan_dir + "/plan.json";
  std::ifstream in(path);
  if (!in) throw Error("no plan here (run evortho plan first)", path);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("not valid JSON: ") + e.what(), path);
  }
  if (Field<std::string>(j, "format", path, "") != "evortho-plan")
    throw Error("not an evortho plan", path, "format");
  if (Field<int>(j, "version", path, "") != SurveyPlan::kFormatVersion)
    throw Error("unsupported plan version", path, "version");
  SurveyPlan plan;
  plan.frames_dir = Field<std::string>(j, "frames_dir", path, "");
  plan.gnss_path = Field<std::string>(j, "gnss_path", path, "");
  plan.camera_path = Field<std::string>(j, "camera_path", path, "");
  plan.num_images = Field<int>(j, "num_images", path, "");
  plan.footprint_m = Field<double>(j, "footprint_m", path, "");
  plan.overlap_m = Field<double>(j, "overlap_m", path, "");
  const nlohmann::json gj = Field<nlohmann::json>(j, "grid", path, "");
  PlanGrid& g = plan.grid;
  g.epsg = Field<int>(gj, "epsg", path, "grid");
  g.x0_m = Field<double>(gj, "x0_m", path, "grid");
  g.y0_m = Field<double>(gj, "y0_m", path, "grid");
  g.resolution_m = Field<double>(gj, "resolution_m", path, "grid");
  g.width_px = Field<int>(gj, "width_px", path, "grid");
  g.height_px = Field<int>(gj, "height_px", path, "grid");
  g.tile_size_px = Field<int>(gj, "tile_size_px", path, "grid");
  if (!(g.resolution_m > 0) || g.width_px <= 0 || g.height_px <= 0 || g.tile_size_px < 16 ||
      g.tile_size_px % 16 != 0 || g.epsg <= 0)
    throw Error("grid must have a positive size, resolution, EPSG and a tile size multiple of 16",
                path, "grid");
  const nlohmann::json pj = Field<nlohmann::json>(j, "parts", path, "");
  if (!pj.is_array() || pj.empty()) throw Error("no parts", path, "parts");
  for (size_t k = 0; k < pj.size(); ++k) {
    const std::string where = "parts[" + std::to_string(k) + "]";
    PlanPart p;
    p.index = Field<int>(pj[k], "index", path, where);
    if (p.index != static_cast<int>(k)) throw Error("parts out of order", path, where + ".index");
    const nlohmann::json core = Field<nlohmann::json>(pj[k], "core_m", path, where);
    if (!core.is_array() || core.size() != 4)
      throw Error("needs 4 values", path, where + ".core_m");
    for (int i = 0; i < 4; ++i) {
      if (core[i].is_null()) continue;  // an outside side: infinite
      if (!core[i].is_number()) throw Error("not a number", path, where + ".core_m");
      p.core_m[i] = core[i].get<double>();
    }
    p.num_core_images = Field<int>(pj[k], "num_core_images", path, where);
    p.images = ReadImageList(PlanPartDir(plan_dir, p.index) + "/images.txt");
    plan.parts.push_back(std::move(p));
  }
  return plan;
}

}  // namespace evortho
