// WriteBuildReport step: <mosaic>.report.md (pipeline/report_internal.h).
#include <cmath>
#include <filesystem>
#include <sstream>

#include "pipeline/report_internal.h"

namespace evortho::report_internal {

std::string ReportMarkdown(const BuildSummary& s, const Scene& scene,
                           const std::string& mosaic_path, const ReportFigures& f,
                           const std::vector<Check>& checks) {
  namespace fs = std::filesystem;
  const OrthoSummary& o = s.ortho;
  const bool sfm_ran = s.sfm.ran;
  std::ostringstream md;
  md << "# Quality report: " << fs::path(mosaic_path).filename().string() << "\n\n";
  md << "Mode: **" << s.mode_used << "**. " << s.images_in << " images in, " << f.registered
     << " registered";
  if (!s.input.skipped.empty()) md << ", " << s.input.skipped.size() << " skipped at load";
  md << ".\n\n## Checks\n\n| check | value | status | rule |\n|---|---|---|---|\n";
  for (const auto& c : checks)
    md << "| " << c.name << " | " << c.value << " | "
       << (c.quality == Quality::kGreen    ? "🟢"
           : c.quality == Quality::kOrange ? "🟠"
                                           : "🔴")
       << " " << QualityName(c.quality) << " | " << c.rule << " |\n";
  md << "\n## Images\n\n- found " << s.input.images_found << ", loaded " << s.input.images_loaded
     << " (positions: " << s.input.position_source << "; camera: " << s.input.camera_source
     << ")\n";
  for (const auto& k : s.input.skipped) md << "- skipped: " << k << "\n";
  if (!s.selection.left_out.empty())
    md << "- left out of the mosaic: " << s.selection.below_min_agl << " below --min-agl, "
       << s.selection.vertical_motion << " climbing or descending (heights over the "
       << SelectionGroundName(s.selection.ground) << ", median " << Fmt(s.selection.median_agl_m, 1)
       << " m)\n";
  if (s.sfm.unregistered_images.size() == s.sfm.unregistered.size()) {
    for (const auto& u : s.sfm.unregistered_images) {
      md << "- not registered by SfM: " << u.name << ": **" << UnregisteredReasonName(u.reason)
         << "** (" << u.detail << ")";
      if (u.overlap_with_registered >= 0)
        md << "; registered images see " << std::lround(100 * u.overlap_with_registered)
           << " % of it";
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
       << " take their GNSS position and the offset and attitude of the nearest registered image "
          "in time;"
          " the others keep their direct pose (`source` in poses.csv)\n";
  if (!s.sfm.unregistered_images.empty()) {
    md << "\n### Pairs tried for the unregistered images\n\n| image | with | matcher | outcome | "
          "putative | inliers |\n"
          "|---|---|---|---|---|---|\n";
    for (const auto& u : s.sfm.unregistered_images)
      for (const auto& p : u.pairs)
        md << "| " << u.name << " | " << p.partner << " | " << MatchStageName(p.stage) << " | "
           << PairOutcomeName(p.outcome) << " | " << p.num_putative << " | " << p.num_inliers
           << " |\n";
  }
  if (sfm_ran) {
    md << "\n## Structure from motion\n\n"
       << (s.sfm.success ? "" : "**Failed**: ") << s.sfm.message << "\n\n"
       << (s.resumed.any()
               ? "- " + s.resumed.BriefReport() + " (work folder; --no-cache to recompute)\n"
               : "")
       << "- median keypoints per image: " << s.sfm.median_keypoints << "\n"
       << "- verified pairs: " << s.sfm.num_verified_pairs
       << ", median inlier matches: " << s.sfm.median_matches << "\n"
       << "- lost pairs matched again: " << s.sfm.num_pairs_recovered_by_priors << " of "
       << s.sfm.num_pairs_tried_by_priors << " verified in bands of the direct poses, "
       << s.sfm.num_pairs_recovered_by_model << " of " << s.sfm.num_pairs_tried_by_model
       << " in bands of the model; " << s.sfm.num_registered_by_pnp
       << " left-over images registered by PnP\n"
       << "- 3D points: " << s.sfm.num_points << ", mean track length "
       << Fmt(s.sfm.mean_track_length, 2) << "\n"
       << "- reprojection RMSE: " << Fmt(s.sfm.rmse_px, 3) << " px\n"
       << "- focal length: initial " << Fmt(s.sfm.focal_initial_px, 1) << " px, optimised "
       << Fmt(s.sfm.focal_final_px, 1) << " px\n";
    if (!s.sfm.given_attitudes.empty()) md << "- " << s.sfm.given_attitudes << "\n";
    for (const auto& c : s.sfm.attitude_contradictions)
      md << "- given attitude contradicted by the images, not used as given: " << c << "\n";
  }
  md << "\n## Cameras (final intrinsics)\n\n| id | size | fx | fy | cx | cy | distortion "
        "|\n|---|---|---|---|---|---|---|\n";
  for (const auto& [id, c] : scene.cameras)
    md << "| " << id << " | " << c.width << "x" << c.height << " | " << Fmt(c.fx, 1) << " | "
       << Fmt(c.fy, 1) << " | " << Fmt(c.cx, 1) << " | " << Fmt(c.cy, 1) << " | "
       << DistortionModelName(c.distortion) << " " << Fmt(c.coeffs[0], 4) << " "
       << Fmt(c.coeffs[1], 4) << " |\n";
  md << "\n## Camera positions vs GNSS\n\nhorizontal RMSE " << Fmt(f.rms_h, 3) << " m (max "
     << Fmt(f.max_h, 3) << " m), vertical RMSE " << Fmt(f.rms_v, 3) << " m over " << f.res_h.size()
     << " images.\n";
  md << "\n## Output\n\n- " << o.width << " x " << o.height << " px at " << Fmt(o.resolution_m, 4)
     << " m/px (median input GSD " << Fmt(o.median_gsd_m, 4) << " m), EPSG:" << o.epsg << ", "
     << o.bands - 1 << (o.bands == 2 ? " band" : " bands") << " + alpha, "
     << (o.bits_per_sample == 16 ? "UInt16" : "Byte") << "\n"
     << "- covered area " << Fmt(f.covered_m2, 0) << " m² (" << Fmt(f.covered_m2 / 1e4, 3) << " ha)\n"
     << "- surface: " << o.surface << "; ground from " << GroundSourceName(s.direct.ground_source)
     << "\n";
  {
    const ViewGsdSummary& v = o.view_gsd;
    md << "- view GSD: median of the frames at their image centre " << Fmt(v.reference_gsd_m, 4)
       << " m; ";
    if (v.cap_gsd_m > 0)
      md << "cap " << Fmt(v.max_gsd_ratio, 2) << "x = " << Fmt(v.cap_gsd_m, 4) << " m left "
         << Fmt(v.removed_area_m2, 0) << " m² transparent (" << Fmt(v.removed_percent, 1)
         << " % of the " << Fmt(v.seen_area_m2, 0) << " m² seen)\n";
    else
      md << "no cap (--max-gsd-ratio 0)\n";
    md << "- output from views coarser than " << Fmt(kCoarseSourceRatio, 0)
       << "x the median: " << Fmt(v.coarse_source_area_m2, 0) << " m² ("
       << Fmt(v.coarse_source_percent, 1) << " %)\n";
  }
  md << "\n## Time and memory\n\n| stage | seconds | peak RSS (MB) |\n|---|---|---|\n";
  for (const auto& t : s.timings)
    md << "| " << t.stage << " | " << Fmt(t.seconds, 1) << " | "
       << Fmt(t.peak_rss_bytes / 1048576.0, 0) << " |\n";
  md << "| **total** | " << Fmt(s.seconds, 1) << " | " << Fmt(s.peak_rss_bytes / 1048576.0, 0)
     << " |\n";
  md << "\n## Pictures\n\nOverlap (frames seeing each ground cell):\n\n![overlap]("
     << fs::path(f.overlap_png).filename().string()
     << ")\n\nCamera positions over the mosaic (green: SfM, orange: direct, blue: given; red line "
        "to the GNSS position):\n\n![cameras]("
     << fs::path(f.cameras_png).filename().string() << ")\n";
  return md.str();
}

}  // namespace evortho::report_internal
