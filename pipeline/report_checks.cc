// WriteBuildReport steps: the shared figures and the checks table
// (pipeline/report_internal.h).
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "core/logging.h"
#include "pipeline/report_internal.h"

namespace evortho::report_internal {

Quality Grade(double v, double green, double orange, bool higher_is_better) {
  if (!std::isfinite(v)) return Quality::kRed;
  if (higher_is_better)
    return v >= green ? Quality::kGreen : v >= orange ? Quality::kOrange : Quality::kRed;
  return v <= green ? Quality::kGreen : v <= orange ? Quality::kOrange : Quality::kRed;
}

std::string Fmt(double v, int digits) {
  std::ostringstream ss;
  ss << std::fixed << std::setprecision(digits) << v;
  return ss.str();
}

ReportFigures ComputeReportFigures(const BuildSummary& s, const Scene& scene,
                                   const std::string& mosaic_path) {
  ReportFigures f;
  f.overlap_png = mosaic_path + ".overlap.png";
  f.cameras_png = mosaic_path + ".cameras.png";
  std::vector<double>& res_h = f.res_h;
  std::vector<double>& res_v = f.res_v;
  double& max_h = f.max_h;
  // Camera positions against GNSS.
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
  f.rms_h = rms(res_h);
  f.rms_v = rms(res_v);

  const OrthoSummary& o = s.ortho;
  f.covered_m2 = double(o.covered_pixels) * o.resolution_m * o.resolution_m;
  f.registered = s.mode_used == "sfm" || s.mode_used == "given poses" ? s.images_registered : 0;
  f.registered_pct = s.images_in > 0 ? 100.0 * f.registered / s.images_in : 0;
  return f;
}

std::vector<Check> QualityChecks(const BuildSummary& s, const ReportFigures& f) {
  const int registered = f.registered;
  const double registered_pct = f.registered_pct;
  const double rms_h = f.rms_h;
  const double median_overlap = f.median_overlap;
  // Checks (Pix4D-style thresholds, scaled to this pipeline).
  std::vector<Check> checks;
  const bool sfm_ran = s.sfm.ran;
  checks.push_back(
      {"Images registered",
       Str() << registered << " of " << s.images_in << " (" << Fmt(registered_pct, 1) << " %)",
       Grade(registered_pct, 95, 60, true), "green >= 95 %, orange >= 60 %"});
  if (sfm_ran) {
    checks.push_back({"Median keypoints per image", std::to_string(s.sfm.median_keypoints),
                      Grade(s.sfm.median_keypoints, 2000, 500, true),
                      "green >= 2000, orange >= 500"});
    checks.push_back({"Median matches per verified pair", std::to_string(s.sfm.median_matches),
                      Grade(s.sfm.median_matches, 200, 50, true), "green >= 200, orange >= 50"});
    checks.push_back({"Reprojection RMSE", Fmt(s.sfm.rmse_px, 3) + " px",
                      Grade(s.sfm.rmse_px, 1.0, 2.0, false), "green <= 1 px, orange <= 2 px"});
    const double focal_change = s.sfm.focal_initial_px > 0
                                    ? 100.0 *
                                          std::abs(s.sfm.focal_final_px - s.sfm.focal_initial_px) /
                                          s.sfm.focal_initial_px
                                    : std::nan("");
    checks.push_back({"Focal length change", Fmt(focal_change, 2) + " %",
                      Grade(focal_change, 5, 15, false), "green <= 5 %, orange <= 15 %"});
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
                      Fmt(s.sfm.scale_sigma_percent, 3) + " % (from " + s.sfm.scale_sources +
                          "; GNSS sigma " + s.sfm.datum_source + ")" +
                          (s.sfm.datum_advice.empty() ? "" : "; " + s.sfm.datum_advice),
                      Grade(s.sfm.scale_sigma_percent, 1, 3, false),
                      "green <= 1 %, orange <= 3 %"});
    checks.push_back({"Absolute horizontal accuracy at the edge (95 %)",
                      Fmt(s.sfm.horizontal_95_m, 3) + " m",
                      Grade(s.sfm.horizontal_95_m, 1e9, 1e9, false),
                      "reported (1 sigma position " + Fmt(s.sfm.horizontal_sigma_m, 3) +
                          " m, ground height " + Fmt(s.sfm.ground_height_sigma_m, 3) + " m)"});
  }
  const ControlPointSummary& cps = s.control_points;
  if (cps.checkpoints_evaluated > 0) {
    const double h = cps.checkpoint_rmse_m.head<2>().norm() / std::sqrt(2.0);
    checks.push_back(
        {"Checkpoints (held out) RMSE X / Y / Z",
         Fmt(cps.checkpoint_rmse_m.x(), 3) + " / " + Fmt(cps.checkpoint_rmse_m.y(), 3) + " / " +
             Fmt(cps.checkpoint_rmse_m.z(), 3) + " m (" +
             std::to_string(cps.checkpoints_evaluated) + " points)",
         Grade(h, 0.05, 0.2, false), "green <= 5 cm per horizontal axis, orange <= 20 cm"});
  }
  if (cps.gcps_evaluated > 0) {
    checks.push_back(
        {"GCP residuals RMSE X / Y / Z",
         Fmt(cps.gcp_rmse_m.x(), 3) + " / " + Fmt(cps.gcp_rmse_m.y(), 3) + " / " +
             Fmt(cps.gcp_rmse_m.z(), 3) + " m (" + std::to_string(cps.gcps_evaluated) + " points)",
         Grade(cps.gcp_rmse_m.norm(), 0.1, 0.3, false), "green <= 10 cm, orange <= 30 cm"});
  }
  checks.push_back({"Camera positions vs GNSS (horizontal RMSE)", Fmt(rms_h, 3) + " m",
                    Grade(rms_h, 5, 15, false), "green <= 5 m, orange <= 15 m"});
  checks.push_back({"Median overlap", Fmt(median_overlap, 1) + " frames",
                    Grade(median_overlap, 5, 2, true), "green >= 5 frames, orange >= 2"});
  return checks;
}

}  // namespace evortho::report_internal
