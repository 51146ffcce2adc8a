// WriteBuildReport step: <mosaic>.report.json (pipeline/report_internal.h).
#include <cmath>
#include <filesystem>

#include "pipeline/report_internal.h"

namespace evortho::report_internal {

namespace {

// The output raster and where it lies: size, cell, CRS, area, surface and the
// ground plane's height (the poses' datum) at the site origin.
nlohmann::json OutputJson(const OrthoSummary& o, const Scene& scene, double covered_m2) {
  using nlohmann::json;
  return {{"path", o.output_path},
          {"epsg", o.epsg},
          {"width", o.width},
          {"height", o.height},
          {"bands", o.bands},
          {"bits_per_sample", o.bits_per_sample},
          {"resolution_m", o.resolution_m},
          {"median_gsd_m", o.median_gsd_m},
          {"covered_area_m2", covered_m2},
          {"frames_used", o.num_frames_used},
          {"surface", o.surface},
          {"ground_alt_m", std::isfinite(o.ground_plane.x())
                               ? json(o.ground_plane.x() + scene.site.origin().alt_m)
                               : json()}};
}

// Control points and checkpoints: errors per point and the RMSEs.
nlohmann::json ControlPointsJson(const ControlPointSummary& cps) {
  using nlohmann::json;
  json pts = json::array();
  for (const ControlPointError& e : cps.points)
    pts.push_back(
        {{"name", e.name},
         {"checkpoint", e.checkpoint},
         {"views", e.views},
         {"error_m",
          e.views >= 2 ? json::array({e.error_m.x(), e.error_m.y(), e.error_m.z()}) : json()}});
  return {{"points", pts},
          {"gcp_rmse_m", {cps.gcp_rmse_m.x(), cps.gcp_rmse_m.y(), cps.gcp_rmse_m.z()}},
          {"checkpoint_rmse_m",
           {cps.checkpoint_rmse_m.x(), cps.checkpoint_rmse_m.y(), cps.checkpoint_rmse_m.z()}}};
}

nlohmann::json ExposureJson(const ExposureSummary& e) {
  return {{"mode", e.gains.empty() ? "none" : e.mode},
          {"overlaps", e.num_overlaps},
          {"gain_min", e.gain_min},
          {"gain_max", e.gain_max},
          {"rms_step_before", e.rms_step_before},
          {"rms_step_after", e.rms_step_after},
          {"blocks_per_side", e.blocks_per_side},
          {"block_bins", e.num_block_bins},
          {"block_gain_min", e.block_gain_min},
          {"block_gain_max", e.block_gain_max},
          {"block_rms_before", e.block_rms_before},
          {"block_rms_after", e.block_rms_after},
          {"seconds", e.seconds}};
}

// Resolution-aware view selection (ortho/view_gsd.h): the cap and the area it
// removed, and the output share taken from views coarser than 2x the median.
nlohmann::json ViewGsdJson(const ViewGsdSummary& v) {
  return {{"gsd_weight", v.gsd_weight},
          {"max_gsd_ratio", v.max_gsd_ratio},
          {"reference_gsd_m", v.reference_gsd_m},
          {"cap_gsd_m", v.cap_gsd_m},
          {"cell_m", v.cell_m},
          {"seen_area_m2", v.seen_area_m2},
          {"removed_area_m2", v.removed_area_m2},
          {"removed_percent", v.removed_percent},
          {"coarse_source_ratio", kCoarseSourceRatio},
          {"coarse_source_area_m2", v.coarse_source_area_m2},
          {"coarse_source_percent", v.coarse_source_percent}};
}

}  // namespace

nlohmann::json ReportJson(const BuildSummary& s, const Scene& scene, const std::string& mosaic_path,
                          const ReportFigures& f, const std::vector<Check>& checks) {
  namespace fs = std::filesystem;
  using nlohmann::json;
  const OrthoSummary& o = s.ortho;
  const ControlPointSummary& cps = s.control_points;
  const bool sfm_ran = s.sfm.ran;
  json j;
  j["mosaic"] = mosaic_path;
  j["mode"] = s.mode_used;
  if (!cps.points.empty()) j["control_points"] = ControlPointsJson(cps);
  j["images"] = {{"found", s.input.images_found},
                 {"loaded", s.input.images_loaded},
                 {"in", s.images_in},
                 {"registered", f.registered},
                 {"skipped", s.input.skipped},
                 {"unregistered", s.sfm.unregistered},
                 {"neighbour_poses", s.sfm.num_neighbour_poses},
                 {"position_source", s.input.position_source},
                 {"camera_source", s.input.camera_source}};
  j["direct"] = {
      {"ground_source", GroundSourceName(s.direct.ground_source)},
      {"ground_up_m", s.direct.ground_up_m},
      {"median_agl_m", s.direct.median_agl_m},
      {"pairs_measured", s.direct.pairs_measured},
      {"pairs_height", s.direct.pairs_height},
      {"pairs_zoom", s.direct.pairs_zoom},
      {"heights_from_image_motion", s.direct.heights_from_image_motion},
      {"heights_refused", s.direct.heights_refused},
      {"frames_vertical_motion", s.direct.frames_vertical_motion},
      {"gnss_white_noise_m",
       std::isfinite(s.direct.gnss_white_noise_m) ? json(s.direct.gnss_white_noise_m) : json()},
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
    j["resumed"] = {{"features_cached", r.features_cached},
                    {"features_total", r.features_total},
                    {"matches", r.matches},
                    {"sfm", r.sfm},
                    {"saved_seconds", r.saved_seconds}};
    if (r.sfm) j["resumed"]["sfm_cache"] = r.sfm_cache_path;
  }
  if (sfm_ran) j["sfm"] = json::parse(s.sfm.json.empty() ? "{}" : s.sfm.json, nullptr, false);
  j["sfm_brief"] = {{"ran", sfm_ran},
                    {"success", s.sfm.success},
                    {"message", s.sfm.message},
                    {"median_keypoints", s.sfm.median_keypoints},
                    {"median_matches", s.sfm.median_matches},
                    {"rmse_px", s.sfm.rmse_px},
                    {"points", s.sfm.num_points},
                    {"focal_initial_px", s.sfm.focal_initial_px},
                    {"focal_final_px", s.sfm.focal_final_px}};
  json cams = json::array();
  for (const auto& [id, c] : scene.cameras)
    cams.push_back({{"camera_id", id},
                    {"width", c.width},
                    {"height", c.height},
                    {"fx", c.fx},
                    {"fy", c.fy},
                    {"cx", c.cx},
                    {"cy", c.cy},
                    {"model", DistortionModelName(c.distortion)},
                    {"coeffs", {c.coeffs[0], c.coeffs[1], c.coeffs[2], c.coeffs[3]}}});
  j["cameras_final"] = cams;
  j["gnss_residuals"] = {
      {"rmse_h_m", f.rms_h}, {"rmse_v_m", f.rms_v}, {"max_h_m", f.max_h}, {"count", f.res_h.size()}};
  j["output"] = OutputJson(o, scene, f.covered_m2);
  j["seams"] = {{"mode", o.seams.mode},
                {"cell_px", o.seams.cell_px},
                {"cells_changed", o.seams.num_cells_changed},
                {"seam_cost_before", o.seams.energy_before},
                {"seam_cost_after", o.seams.energy_after},
                {"seconds", o.seams.seconds}};
  j["exposure"] = ExposureJson(o.exposure);
  j["view_gsd"] = ViewGsdJson(o.view_gsd);
  j["occlusion"] = {{"rays_tested", o.occlusion_rays}, {"rays_hidden", o.occluded_rays}};
  json timings = json::array();
  for (const auto& t : s.timings)
    timings.push_back({{"stage", t.stage},
                       {"seconds", t.seconds},
                       {"peak_rss_mb", t.peak_rss_bytes / 1048576.0}});
  j["timings"] = timings;
  j["seconds"] = s.seconds;
  j["peak_rss_mb"] = s.peak_rss_bytes / 1048576.0;
  json jc = json::array();
  for (const auto& c : checks)
    jc.push_back({{"check", c.name},
                  {"value", c.value},
                  {"status", QualityName(c.quality)},
                  {"rule", c.rule}});
  j["checks"] = jc;
  j["pictures"] = {{"overlap", fs::path(f.overlap_png).filename().string()},
                   {"cameras", fs::path(f.cameras_png).filename().string()}};
  return j;
}

}  // namespace evortho::report_internal
