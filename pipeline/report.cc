#include "pipeline/report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <gdal_priv.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/geotiff.h"
#include "io/image_io.h"
#include "pipeline/build.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

struct Check {
  std::string name;
  std::string value;
  Quality quality;
  std::string rule;
};

Quality Grade(double v, double green, double orange, bool higher_is_better) {
  if (!std::isfinite(v)) return Quality::kRed;
  if (higher_is_better) return v >= green ? Quality::kGreen : v >= orange ? Quality::kOrange : Quality::kRed;
  return v <= green ? Quality::kGreen : v <= orange ? Quality::kOrange : Quality::kRed;
}

std::string Fmt(double v, int digits = 2) {
  std::ostringstream ss;
  ss << std::fixed << std::setprecision(digits) << v;
  return ss.str();
}

// Mosaic grid: pixel (col,row) -> UTM.
struct Grid {
  double x0, y0, dx, dy;  // top-left corner, pixel size (dy < 0)
  int width, height;
};

// Number of frames that see each cell of a coarse grid over the mosaic.
cv::Mat OverlapCounts(const Scene& scene, const Grid& g, int cols, int rows) {
  cv::Mat counts(rows, cols, CV_16U, cv::Scalar(0));
  const double ground = scene.ground_up_m.value_or(0.0);
  const double sx = double(g.width) / cols, sy = double(g.height) / rows;
#pragma omp parallel for schedule(dynamic)
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double e = g.x0 + (c + 0.5) * sx * g.dx;
      const double n = g.y0 + (r + 0.5) * sy * g.dy;
      Eigen::Vector3d enu = scene.site.EnuFromUtm(Eigen::Vector3d(e, n, 0));
      enu.z() = ground;
      int k = 0;
      for (const auto& im : scene.images) {
        if (!im.HasPose()) continue;
        const Camera& cam = scene.cameras.at(im.camera_id);
        const Eigen::Vector3d p = im.cam_from_world * enu;
        if (p.z() <= 0) continue;
        const Eigen::Vector2d px = cam.ImgFromCam(p);
        if (px.x() >= 0 && px.y() >= 0 && px.x() <= cam.width - 1 && px.y() <= cam.height - 1) ++k;
      }
      counts.at<uint16_t>(r, c) = static_cast<uint16_t>(std::min(k, 65535));
    }
  }
  return counts;
}

cv::Mat ReadPreview(const std::string& path, int cols, int rows, cv::Mat* alpha) {
  EnsureGdalRegistered();
  GDALDatasetUniquePtr ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER));
  if (!ds) return {};
  const int bands = ds->GetRasterCount();
  std::vector<cv::Mat> ch;
  for (int b = 1; b <= bands; ++b) {
    cv::Mat m(rows, cols, CV_8U);
    GDALRasterIOExtraArg extra;
    INIT_RASTERIO_EXTRA_ARG(extra);
    extra.eResampleAlg = GRIORA_Average;
    if (ds->GetRasterBand(b)->RasterIO(GF_Read, 0, 0, ds->GetRasterXSize(), ds->GetRasterYSize(),
                                       m.data, cols, rows, GDT_Byte, 0, 0, &extra) != CE_None)
      return {};
    ch.push_back(m);
  }
  cv::Mat bgr;
  if (bands >= 4) {
    *alpha = ch[3];
    cv::merge(std::vector<cv::Mat>{ch[2], ch[1], ch[0]}, bgr);
  } else if (bands == 2) {
    *alpha = ch[1];
    cv::cvtColor(ch[0], bgr, cv::COLOR_GRAY2BGR);
  } else {
    *alpha = cv::Mat(rows, cols, CV_8U, cv::Scalar(255));
    cv::merge(std::vector<cv::Mat>(3, ch[0]), bgr);
  }
  return bgr;
}

}  // namespace

std::string QualityName(Quality q) {
  switch (q) {
    case Quality::kGreen: return "green";
    case Quality::kOrange: return "orange";
    case Quality::kRed: return "red";
  }
  return "red";
}

void WriteBuildReport(const BuildSummary& s, const Scene& scene, const std::string& mosaic_path,
                      std::string* json_path_out, std::string* md_path_out) {
  const std::string json_path = mosaic_path + ".report.json";
  const std::string md_path = mosaic_path + ".report.md";
  const std::string overlap_png = mosaic_path + ".overlap.png";
  const std::string cameras_png = mosaic_path + ".cameras.png";

  // Camera positions against GNSS.
  std::vector<double> res_h, res_v;
  double max_h = 0;
  for (const auto& im : scene.images) {
    if (!im.HasPose() || !im.prior.valid) continue;
    const Eigen::Vector3d d = CenterInWorld(im.cam_from_world) - im.prior.position_in_world;
    res_h.push_back(d.head<2>().squaredNorm());
    res_v.push_back(d.z() * d.z());
    max_h = std::max(max_h, d.head<2>().norm());
  }
  auto rms = [](const std::vector<double>& sq) {
    if (sq.empty()) return 0.0;
    double a = 0;
    for (double v : sq) a += v;
    return std::sqrt(a / sq.size());
  };
  const double rms_h = rms(res_h), rms_v = rms(res_v);

  const OrthoSummary& o = s.ortho;
  const double covered_m2 = double(o.covered_pixels) * o.resolution_m * o.resolution_m;
  const int registered = s.mode_used == "sfm" || s.mode_used == "given poses" ? s.images_registered : 0;
  const double registered_pct = s.images_in > 0 ? 100.0 * registered / s.images_in : 0;

  // Pictures.
  Grid g{o.geotransform[0], o.geotransform[3], o.geotransform[1], o.geotransform[5], o.width, o.height};
  const double scale = 512.0 / std::max(1, std::max(o.width, o.height));
  const int cols = std::max(1, static_cast<int>(std::round(o.width * std::min(1.0, scale))));
  const int rows = std::max(1, static_cast<int>(std::round(o.height * std::min(1.0, scale))));
  double median_overlap = std::nan("");
  std::string overlap_status = "not computed";
  if (o.width > 0 && o.height > 0) {
    const int oc = std::max(1, cols / 4), orows = std::max(1, rows / 4);
    cv::Mat counts = OverlapCounts(scene, g, oc, orows);
    std::vector<double> seen;
    for (int r = 0; r < counts.rows; ++r)
      for (int c = 0; c < counts.cols; ++c)
        if (counts.at<uint16_t>(r, c) > 0) seen.push_back(counts.at<uint16_t>(r, c));
    median_overlap = Median(seen);
    cv::Mat vis8;
    counts.convertTo(vis8, CV_8U, 255.0 / 10.0);  // 10+ frames = top of the ramp
    cv::Mat colour;
    cv::applyColorMap(vis8, colour, cv::COLORMAP_VIRIDIS);
    colour.setTo(cv::Scalar(255, 255, 255), counts == 0);
    cv::resize(colour, colour, cv::Size(cols, rows), 0, 0, cv::INTER_NEAREST);
    for (int k = 1; k <= 10; ++k) {  // legend
      cv::Mat swatch(1, 1, CV_8U, cv::Scalar(std::min(255, k * 255 / 10)));
      cv::Mat sc;
      cv::applyColorMap(swatch, sc, cv::COLORMAP_VIRIDIS);
      const cv::Vec3b v = sc.at<cv::Vec3b>(0, 0);
      cv::rectangle(colour, cv::Rect(4 + (k - 1) * 14, 4, 14, 10), cv::Scalar(v[0], v[1], v[2]), cv::FILLED);
    }
    cv::putText(colour, "1..10+ frames", cv::Point(4, 28), cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1);
    WriteImageAtomic(overlap_png, colour);
    overlap_status = overlap_png;

    cv::Mat alpha;
    cv::Mat preview = ReadPreview(o.output_path.empty() ? mosaic_path : o.output_path, cols, rows, &alpha);
    if (!preview.empty()) {
      preview.setTo(cv::Scalar(255, 255, 255), alpha == 0);
      for (const auto& im : scene.images) {
        if (!im.HasPose()) continue;
        const Eigen::Vector3d utm = scene.site.UtmFromEnu(CenterInWorld(im.cam_from_world));
        const cv::Point p(static_cast<int>((utm.x() - g.x0) / g.dx * cols / g.width),
                          static_cast<int>((utm.y() - g.y0) / g.dy * rows / g.height));
        if (im.prior.valid) {
          const Eigen::Vector3d gu = scene.site.UtmFromEnu(im.prior.position_in_world);
          const cv::Point q(static_cast<int>((gu.x() - g.x0) / g.dx * cols / g.width),
                            static_cast<int>((gu.y() - g.y0) / g.dy * rows / g.height));
          cv::line(preview, p, q, cv::Scalar(0, 0, 255), 1, cv::LINE_AA);
        }
        const cv::Scalar colour = im.pose_source == PoseSource::kSfm     ? cv::Scalar(0, 200, 0)
                                  : im.pose_source == PoseSource::kGiven ? cv::Scalar(255, 128, 0)
                                                                         : cv::Scalar(0, 140, 255);
        cv::circle(preview, p, 3, colour, cv::FILLED, cv::LINE_AA);
      }
      WriteImageAtomic(cameras_png, preview);
    }
  }

  // Checks (Pix4D-style thresholds, scaled to this pipeline).
  std::vector<Check> checks;
  const bool sfm_ran = s.sfm.ran;
  checks.push_back({"Images registered", Str() << registered << " of " << s.images_in << " (" << Fmt(registered_pct, 1) << " %)",
                    Grade(registered_pct, 95, 60, true), "green >= 95 %, orange >= 60 %"});
  if (sfm_ran) {
    checks.push_back({"Median keypoints per image", std::to_string(s.sfm.median_keypoints),
                      Grade(s.sfm.median_keypoints, 2000, 500, true), "green >= 2000, orange >= 500"});
    checks.push_back({"Median matches per verified pair", std::to_string(s.sfm.median_matches),
                      Grade(s.sfm.median_matches, 200, 50, true), "green >= 200, orange >= 50"});
    checks.push_back({"Reprojection RMSE", Fmt(s.sfm.rmse_px, 3) + " px", Grade(s.sfm.rmse_px, 1.0, 2.0, false),
                      "green <= 1 px, orange <= 2 px"});
    const double focal_change = s.sfm.focal_initial_px > 0
                                    ? 100.0 * std::abs(s.sfm.focal_final_px - s.sfm.focal_initial_px) / s.sfm.focal_initial_px
                                    : std::nan("");
    checks.push_back({"Focal length change", Fmt(focal_change, 2) + " %", Grade(focal_change, 5, 15, false),
                      "green <= 5 %, orange <= 15 %"});
    // An image the registered ones mostly see should have registered.
    std::string overlapped;
    int num_overlapped = 0;
    for (const auto& u : s.sfm.unregistered_images)
      if (u.overlap_with_registered >= 0.5) {
        overlapped += (num_overlapped++ ? ", " : ": ") + u.name;
      }
    checks.push_back({"Unregistered images >= 50 % seen by registered ones",
                      std::to_string(num_overlapped) + overlapped,
                      num_overlapped == 0 ? Quality::kGreen : Quality::kRed,
                      "green: none (reasons under Images)"});
  }
  if (sfm_ran && s.sfm.datum_valid) {
    // Scale and place are only as good as what fixed them.
    checks.push_back({"Ground scale uncertainty (1 sigma)",
                      Fmt(s.sfm.scale_sigma_percent, 3) + " % (from " + s.sfm.scale_sources + "; GNSS sigma " +
                          s.sfm.datum_source + ")" +
                          (s.sfm.datum_advice.empty() ? "" : "; " + s.sfm.datum_advice),
                      Grade(s.sfm.scale_sigma_percent, 1, 3, false), "green <= 1 %, orange <= 3 %"});
    checks.push_back({"Absolute horizontal accuracy at the edge (95 %)", Fmt(s.sfm.horizontal_95_m, 3) + " m",
                      Grade(s.sfm.horizontal_95_m, 1e9, 1e9, false), "reported (1 sigma position " +
                          Fmt(s.sfm.horizontal_sigma_m, 3) + " m, ground height " +
                          Fmt(s.sfm.ground_height_sigma_m, 3) + " m)"});
  }
  const ControlPointSummary& cps = s.control_points;
  if (cps.checkpoints_evaluated > 0) {
    const double h = cps.checkpoint_rmse_m.head<2>().norm() / std::sqrt(2.0);
    checks.push_back({"Checkpoints (held out) RMSE X / Y / Z",
                      Fmt(cps.checkpoint_rmse_m.x(), 3) + " / " + Fmt(cps.checkpoint_rmse_m.y(), 3) + " / " +
                          Fmt(cps.checkpoint_rmse_m.z(), 3) + " m (" + std::to_string(cps.checkpoints_evaluated) +
                          " points)",
                      Grade(h, 0.05, 0.2, false), "green <= 5 cm per horizontal axis, orange <= 20 cm"});
  }
  if (cps.gcps_evaluated > 0) {
    checks.push_back({"GCP residuals RMSE X / Y / Z",
                      Fmt(cps.gcp_rmse_m.x(), 3) + " / " + Fmt(cps.gcp_rmse_m.y(), 3) + " / " +
                          Fmt(cps.gcp_rmse_m.z(), 3) + " m (" + std::to_string(cps.gcps_evaluated) + " points)",
                      Grade(cps.gcp_rmse_m.norm(), 0.1, 0.3, false), "green <= 10 cm, orange <= 30 cm"});
  }
  checks.push_back({"Camera positions vs GNSS (horizontal RMSE)", Fmt(rms_h, 3) + " m",
                    Grade(rms_h, 5, 15, false), "green <= 5 m, orange <= 15 m"});
  checks.push_back({"Median overlap", Fmt(median_overlap, 1) + " frames", Grade(median_overlap, 5, 2, true),
                    "green >= 5 frames, orange >= 2"});

  json j_cp;
  if (!cps.points.empty()) {
    json pts = json::array();
    for (const ControlPointError& e : cps.points)
      pts.push_back({{"name", e.name}, {"checkpoint", e.checkpoint}, {"views", e.views},
                     {"error_m", e.views >= 2 ? json::array({e.error_m.x(), e.error_m.y(), e.error_m.z()}) : json()}});
    j_cp = {{"points", pts},
            {"gcp_rmse_m", {cps.gcp_rmse_m.x(), cps.gcp_rmse_m.y(), cps.gcp_rmse_m.z()}},
            {"checkpoint_rmse_m", {cps.checkpoint_rmse_m.x(), cps.checkpoint_rmse_m.y(), cps.checkpoint_rmse_m.z()}}};
  }
  json j;
  j["mosaic"] = mosaic_path;
  j["mode"] = s.mode_used;
  if (!j_cp.is_null()) j["control_points"] = j_cp;
  j["images"] = {{"found", s.input.images_found},
                 {"loaded", s.input.images_loaded},
                 {"in", s.images_in},
                 {"registered", registered},
                 {"skipped", s.input.skipped},
                 {"unregistered", s.sfm.unregistered},
                 {"neighbour_poses", s.sfm.num_neighbour_poses},
                 {"position_source", s.input.position_source},
                 {"camera_source", s.input.camera_source}};
  j["direct"] = {{"ground_source", GroundSourceName(s.direct.ground_source)},
                 {"ground_up_m", s.direct.ground_up_m},
                 {"median_agl_m", s.direct.median_agl_m},
                 {"pairs_measured", s.direct.pairs_measured},
                 {"pairs_height", s.direct.pairs_height},
                 {"pairs_zoom", s.direct.pairs_zoom},
                 {"heights_from_image_motion", s.direct.heights_from_image_motion},
                 {"heights_refused", s.direct.heights_refused},
                 {"frames_vertical_motion", s.direct.frames_vertical_motion},
                 {"gnss_white_noise_m", std::isfinite(s.direct.gnss_white_noise_m) ? json(s.direct.gnss_white_noise_m) : json()},
                 {"positions_smoothed", s.direct.positions_smoothed}};
  {
    const FrameSelectionSummary& fs = s.selection;
    json left_out = json::array();
    for (int i : fs.left_out) left_out.push_back(scene.images.at(i).name);
    j["mosaic_frames"] = {{"applied", fs.applied},
                          {"ground", SelectionGroundName(fs.ground)},
                          {"posed", fs.frames_posed},
                          {"below_min_agl", fs.below_min_agl},
                          {"vertical_motion", fs.vertical_motion},
                          {"median_agl_m", fs.median_agl_m},
                          {"left_out", left_out}};
  }
  {
    const ResumeSummary& r = s.resumed;
    j["resumed"] = {{"features_cached", r.features_cached}, {"features_total", r.features_total},
                    {"matches", r.matches}, {"sfm", r.sfm}, {"saved_seconds", r.saved_seconds}};
    if (r.sfm) j["resumed"]["sfm_cache"] = r.sfm_cache_path;
  }
  if (sfm_ran) j["sfm"] = json::parse(s.sfm.json.empty() ? "{}" : s.sfm.json, nullptr, false);
  j["sfm_brief"] = {{"ran", sfm_ran}, {"success", s.sfm.success}, {"message", s.sfm.message},
                    {"median_keypoints", s.sfm.median_keypoints}, {"median_matches", s.sfm.median_matches},
                    {"rmse_px", s.sfm.rmse_px}, {"points", s.sfm.num_points},
                    {"focal_initial_px", s.sfm.focal_initial_px}, {"focal_final_px", s.sfm.focal_final_px}};
  json cams = json::array();
  for (const auto& [id, c] : scene.cameras)
    cams.push_back({{"camera_id", id}, {"width", c.width}, {"height", c.height}, {"fx", c.fx}, {"fy", c.fy},
                    {"cx", c.cx}, {"cy", c.cy}, {"model", DistortionModelName(c.distortion)},
                    {"coeffs", {c.coeffs[0], c.coeffs[1], c.coeffs[2], c.coeffs[3]}}});
  j["cameras_final"] = cams;
  j["gnss_residuals"] = {{"rmse_h_m", rms_h}, {"rmse_v_m", rms_v}, {"max_h_m", max_h}, {"count", res_h.size()}};
  j["output"] = {{"path", o.output_path}, {"epsg", o.epsg}, {"width", o.width}, {"height", o.height},
                 {"resolution_m", o.resolution_m}, {"median_gsd_m", o.median_gsd_m},
                 {"covered_area_m2", covered_m2}, {"frames_used", o.num_frames_used},
                 {"surface", o.surface}};
  j["seams"] = {{"mode", o.seams.mode}, {"cell_px", o.seams.cell_px},
                {"cells_changed", o.seams.num_cells_changed},
                {"seam_cost_before", o.seams.energy_before}, {"seam_cost_after", o.seams.energy_after},
                {"seconds", o.seams.seconds}};
  {
    const ExposureSummary& e = o.exposure;
    j["exposure"] = {{"mode", e.gains.empty() ? "none" : e.mode}, {"overlaps", e.num_overlaps},
                     {"gain_min", e.gain_min}, {"gain_max", e.gain_max},
                     {"rms_step_before", e.rms_step_before}, {"rms_step_after", e.rms_step_after},
                     {"blocks_per_side", e.blocks_per_side}, {"block_bins", e.num_block_bins},
                     {"block_gain_min", e.block_gain_min}, {"block_gain_max", e.block_gain_max},
                     {"block_rms_before", e.block_rms_before}, {"block_rms_after", e.block_rms_after},
                     {"seconds", e.seconds}};
  }
  j["occlusion"] = {{"rays_tested", o.occlusion_rays}, {"rays_hidden", o.occluded_rays}};
  json timings = json::array();
  for (const auto& t : s.timings)
    timings.push_back({{"stage", t.stage}, {"seconds", t.seconds}, {"peak_rss_mb", t.peak_rss_bytes / 1048576.0}});
  j["timings"] = timings;
  j["seconds"] = s.seconds;
  j["peak_rss_mb"] = s.peak_rss_bytes / 1048576.0;
  json jc = json::array();
  for (const auto& c : checks)
    jc.push_back({{"check", c.name}, {"value", c.value}, {"status", QualityName(c.quality)}, {"rule", c.rule}});
  j["checks"] = jc;
  j["pictures"] = {{"overlap", fs::path(overlap_png).filename().string()},
                   {"cameras", fs::path(cameras_png).filename().string()}};

  std::ostringstream md;
  md << "# Quality report: " << fs::path(mosaic_path).filename().string() << "\n\n";
  md << "Mode: **" << s.mode_used << "**. " << s.images_in << " images in, " << registered << " registered";
  if (!s.input.skipped.empty()) md << ", " << s.input.skipped.size() << " skipped at load";
  md << ".\n\n## Checks\n\n| check | value | status | rule |\n|---|---|---|---|\n";
  for (const auto& c : checks)
    md << "| " << c.name << " | " << c.value << " | " << (c.quality == Quality::kGreen ? "🟢" : c.quality == Quality::kOrange ? "🟠" : "🔴")
       << " " << QualityName(c.quality) << " | " << c.rule << " |\n";
  md << "\n## Images\n\n- found " << s.input.images_found << ", loaded " << s.input.images_loaded
     << " (positions: " << s.input.position_source << "; camera: " << s.input.camera_source << ")\n";
  for (const auto& k : s.input.skipped) md << "- skipped: " << k << "\n";
  if (!s.selection.left_out.empty())
    md << "- left out of the mosaic: " << s.selection.below_min_agl << " below --min-agl, "
       << s.selection.vertical_motion << " climbing or descending (heights over the "
       << SelectionGroundName(s.selection.ground) << ", median " << Fmt(s.selection.median_agl_m, 1)
       << " m)\n";
  if (s.sfm.unregistered_images.size() == s.sfm.unregistered.size()) {
    for (const auto& u : s.sfm.unregistered_images) {
      md << "- not registered by SfM: " << u.name << ": **" << UnregisteredReasonName(u.reason) << "** ("
         << u.detail << ")";
      if (u.overlap_with_registered >= 0)
        md << "; registered images see " << std::lround(100 * u.overlap_with_registered) << " % of it";
      md << "\n";
    }
  } else {
    for (const auto& u : s.sfm.unregistered) md << "- not registered by SfM: " << u << "\n";
  }
  if (s.sfm.num_axis_outliers > 0)
    md << "- of those, " << s.sfm.num_axis_outliers
       << " were reconstructed looking far from the other images of their camera (false matches)"
          " and set aside\n";
  if (!s.sfm.unregistered.empty())
    md << "- of the unregistered images, " << s.sfm.num_neighbour_poses
       << " take their GNSS position and the offset and attitude of the nearest registered image in time;"
          " the others keep their direct pose (`source` in poses.csv)\n";
  if (!s.sfm.unregistered_images.empty()) {
    md << "\n### Pairs tried for the unregistered images\n\n| image | with | matcher | outcome | putative | inliers |\n"
          "|---|---|---|---|---|---|\n";
    for (const auto& u : s.sfm.unregistered_images)
      for (const auto& p : u.pairs)
        md << "| " << u.name << " | " << p.partner << " | " << MatchStageName(p.stage) << " | "
           << PairOutcomeName(p.outcome) << " | " << p.num_putative << " | " << p.num_inliers << " |\n";
  }
  if (sfm_ran) {
    md << "\n## Structure from motion\n\n" << (s.sfm.success ? "" : "**Failed**: ") << s.sfm.message << "\n\n"
       << (s.resumed.any() ? "- " + s.resumed.BriefReport() + " (work folder; --no-cache to recompute)\n" : "")
       << "- median keypoints per image: " << s.sfm.median_keypoints << "\n"
       << "- verified pairs: " << s.sfm.num_verified_pairs << ", median inlier matches: " << s.sfm.median_matches << "\n"
       << "- lost pairs matched again: " << s.sfm.num_pairs_recovered_by_priors << " of "
       << s.sfm.num_pairs_tried_by_priors << " verified in bands of the direct poses, "
       << s.sfm.num_pairs_recovered_by_model << " of " << s.sfm.num_pairs_tried_by_model
       << " in bands of the model; " << s.sfm.num_registered_by_pnp << " left-over images registered by PnP\n"
       << "- 3D points: " << s.sfm.num_points << ", mean track length " << Fmt(s.sfm.mean_track_length, 2) << "\n"
       << "- reprojection RMSE: " << Fmt(s.sfm.rmse_px, 3) << " px\n"
       << "- focal length: initial " << Fmt(s.sfm.focal_initial_px, 1) << " px, optimised "
       << Fmt(s.sfm.focal_final_px, 1) << " px\n";
    if (!s.sfm.given_attitudes.empty()) md << "- " << s.sfm.given_attitudes << "\n";
    for (const auto& c : s.sfm.attitude_contradictions)
      md << "- given attitude contradicted by the images, not used as given: " << c << "\n";
  }
  md << "\n## Cameras (final intrinsics)\n\n| id | size | fx | fy | cx | cy | distortion |\n|---|---|---|---|---|---|---|\n";
  for (const auto& [id, c] : scene.cameras)
    md << "| " << id << " | " << c.width << "x" << c.height << " | " << Fmt(c.fx, 1) << " | " << Fmt(c.fy, 1) << " | "
       << Fmt(c.cx, 1) << " | " << Fmt(c.cy, 1) << " | " << DistortionModelName(c.distortion) << " "
       << Fmt(c.coeffs[0], 4) << " " << Fmt(c.coeffs[1], 4) << " |\n";
  md << "\n## Camera positions vs GNSS\n\nhorizontal RMSE " << Fmt(rms_h, 3) << " m (max " << Fmt(max_h, 3)
     << " m), vertical RMSE " << Fmt(rms_v, 3) << " m over " << res_h.size() << " images.\n";
  md << "\n## Output\n\n- " << o.width << " x " << o.height << " px at " << Fmt(o.resolution_m, 4)
     << " m/px (median input GSD " << Fmt(o.median_gsd_m, 4) << " m), EPSG:" << o.epsg << "\n"
     << "- covered area " << Fmt(covered_m2, 0) << " m² (" << Fmt(covered_m2 / 1e4, 3) << " ha)\n"
     << "- surface: " << o.surface << "; ground from " << GroundSourceName(s.direct.ground_source) << "\n";
  md << "\n## Time and memory\n\n| stage | seconds | peak RSS (MB) |\n|---|---|---|\n";
  for (const auto& t : s.timings)
    md << "| " << t.stage << " | " << Fmt(t.seconds, 1) << " | " << Fmt(t.peak_rss_bytes / 1048576.0, 0) << " |\n";
  md << "| **total** | " << Fmt(s.seconds, 1) << " | " << Fmt(s.peak_rss_bytes / 1048576.0, 0) << " |\n";
  md << "\n## Pictures\n\nOverlap (frames seeing each ground cell):\n\n![overlap](" << fs::path(overlap_png).filename().string()
     << ")\n\nCamera positions over the mosaic (green: SfM, orange: direct, blue: given; red line to the GNSS position):\n\n![cameras]("
     << fs::path(cameras_png).filename().string() << ")\n";

  WriteTextFileAtomic(json_path, j.dump(2) + "\n");
  WriteTextFileAtomic(md_path, md.str());
  LogInfo("report", "quality report: " + md_path);
  if (json_path_out) *json_path_out = json_path;
  if (md_path_out) *md_path_out = md_path;
}

}  // namespace evortho
