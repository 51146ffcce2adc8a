// The named steps of the quality report against known truth: the grading
// rule, the GNSS residual figures, the checks table and the JSON / Markdown
// built from them (pipeline/report_internal.h).
#include <gtest/gtest.h>

#include <cmath>

#include "pipeline/report_internal.h"

namespace evortho {
namespace {
using namespace report_internal;

// An image whose camera centre is `centre` with a GNSS prior at `gnss`.
Image ImageAt(const std::string& name, const Eigen::Vector3d& centre, const Eigen::Vector3d& gnss) {
  Image im;
  im.name = name;
  im.pose_source = PoseSource::kSfm;
  im.cam_from_world = Rigid3d(Eigen::Quaterniond::Identity(), -centre);
  im.prior.valid = true;
  im.prior.position_in_world = gnss;
  return im;
}

const Check* Find(const std::vector<Check>& checks, const std::string& name) {
  for (const Check& c : checks)
    if (c.name == name) return &c;
  return nullptr;
}

TEST(ReportSteps, GradeIsGreenOrangeRedByTheThresholds) {
  EXPECT_EQ(Grade(96, 95, 60, true), Quality::kGreen);
  EXPECT_EQ(Grade(95, 95, 60, true), Quality::kGreen);
  EXPECT_EQ(Grade(60, 95, 60, true), Quality::kOrange);
  EXPECT_EQ(Grade(59.9, 95, 60, true), Quality::kRed);
  EXPECT_EQ(Grade(0.5, 1, 2, false), Quality::kGreen);
  EXPECT_EQ(Grade(1.5, 1, 2, false), Quality::kOrange);
  EXPECT_EQ(Grade(2.5, 1, 2, false), Quality::kRed);
  EXPECT_EQ(Grade(std::nan(""), 1, 2, false), Quality::kRed);
  EXPECT_EQ(Fmt(3.14159, 3), "3.142");
  EXPECT_EQ(Fmt(2.0), "2.00");
}

TEST(ReportSteps, FiguresFromTheCameraCentresAndGnss) {
  Scene scene;
  // Horizontal residuals 3 m and 4 m (RMS sqrt(12.5)), vertical 1 m and 0.
  scene.images.push_back(ImageAt("a", {3, 0, 31}, {0, 0, 30}));
  scene.images.push_back(ImageAt("b", {10, 4, 30}, {10, 0, 30}));
  Image unposed = ImageAt("c", {0, 0, 0}, {50, 50, 50});
  unposed.pose_source = PoseSource::kNone;
  scene.images.push_back(unposed);
  BuildSummary s;
  s.mode_used = "sfm";
  s.images_in = 3;
  s.images_registered = 2;
  s.ortho.covered_pixels = 400;
  s.ortho.resolution_m = 0.5;
  const ReportFigures f = ComputeReportFigures(s, scene, "/tmp/m.tif");
  EXPECT_EQ(f.res_h.size(), 2u);
  EXPECT_NEAR(f.rms_h, std::sqrt(12.5), 1e-12);
  EXPECT_NEAR(f.rms_v, std::sqrt(0.5), 1e-12);
  EXPECT_NEAR(f.max_h, 4, 1e-12);
  EXPECT_DOUBLE_EQ(f.covered_m2, 100);
  EXPECT_EQ(f.registered, 2);
  EXPECT_NEAR(f.registered_pct, 200.0 / 3, 1e-12);
  EXPECT_EQ(f.overlap_png, "/tmp/m.tif.overlap.png");
  EXPECT_EQ(f.cameras_png, "/tmp/m.tif.cameras.png");
  // Direct mode registers nothing.
  s.mode_used = "direct";
  EXPECT_EQ(ComputeReportFigures(s, scene, "/tmp/m.tif").registered, 0);
}

TEST(ReportSteps, ChecksGradeTheFigures) {
  BuildSummary s;
  s.mode_used = "sfm";
  s.images_in = 20;
  s.sfm.ran = true;
  s.sfm.median_keypoints = 1000;
  s.sfm.median_matches = 300;
  s.sfm.rmse_px = 0.7;
  s.sfm.focal_initial_px = 1000;
  s.sfm.focal_final_px = 1100;  // 10 %
  ReportFigures f;
  f.registered = 19;
  f.registered_pct = 95;
  f.rms_h = 7;
  f.median_overlap = 1;
  const std::vector<Check> checks = QualityChecks(s, f);
  auto quality = [&](const std::string& name) {
    const Check* c = Find(checks, name);
    EXPECT_NE(c, nullptr) << name;
    return c ? c->quality : Quality::kRed;
  };
  EXPECT_EQ(quality("Images registered"), Quality::kGreen);
  EXPECT_EQ(Find(checks, "Images registered")->value, "19 of 20 (95.0 %)");
  EXPECT_EQ(quality("Median keypoints per image"), Quality::kOrange);
  EXPECT_EQ(quality("Median matches per verified pair"), Quality::kGreen);
  EXPECT_EQ(quality("Reprojection RMSE"), Quality::kGreen);
  EXPECT_EQ(quality("Focal length change"), Quality::kOrange);
  EXPECT_EQ(Find(checks, "Focal length change")->value, "10.00 %");
  EXPECT_EQ(quality("Unregistered images >= 50 % seen by registered ones"), Quality::kGreen);
  EXPECT_EQ(quality("Camera positions vs GNSS (horizontal RMSE)"), Quality::kOrange);
  EXPECT_EQ(quality("Median overlap"), Quality::kRed);
  // Without SfM only the images, GNSS and overlap checks.
  s.sfm.ran = false;
  const std::vector<Check> direct = QualityChecks(s, f);
  EXPECT_EQ(direct.size(), 3u);
  EXPECT_EQ(Find(direct, "Reprojection RMSE"), nullptr);
}

TEST(ReportSteps, JsonAndMarkdownCarryTheFiguresAndChecks) {
  Scene scene;
  scene.images.push_back(ImageAt("a", {3, 0, 31}, {0, 0, 30}));
  BuildSummary s;
  s.mode_used = "sfm";
  s.images_in = 1;
  s.images_registered = 1;
  const ReportFigures f = ComputeReportFigures(s, scene, "/tmp/m.tif");
  const std::vector<Check> checks = {{"A check", "42 m", Quality::kOrange, "rule"}};
  const nlohmann::json j = ReportJson(s, scene, "/tmp/m.tif", f, checks);
  EXPECT_EQ(j["mode"], "sfm");
  EXPECT_EQ(j["images"]["registered"], 1);
  EXPECT_DOUBLE_EQ(j["gnss_residuals"]["rmse_h_m"].get<double>(), 3);
  EXPECT_DOUBLE_EQ(j["gnss_residuals"]["rmse_v_m"].get<double>(), 1);
  EXPECT_EQ(j["gnss_residuals"]["count"], 1);
  ASSERT_EQ(j["checks"].size(), 1u);
  EXPECT_EQ(j["checks"][0]["status"], "orange");
  EXPECT_EQ(j["pictures"]["overlap"], "m.tif.overlap.png");
  const std::string md = ReportMarkdown(s, scene, "/tmp/m.tif", f, checks);
  EXPECT_NE(md.find("# Quality report: m.tif"), std::string::npos) << md;
  EXPECT_NE(md.find("| A check | 42 m | 🟠 orange | rule |"), std::string::npos) << md;
  EXPECT_NE(md.find("horizontal RMSE 3.000 m (max 3.000 m), vertical RMSE 1.000 m over 1 images"),
            std::string::npos)
      << md;
}

TEST(ReportSteps, ViewGsdCapAndCoarseShareAreReported) {
  Scene scene;
  scene.images.push_back(ImageAt("a", {0, 0, 30}, {0, 0, 30}));
  BuildSummary s;
  s.mode_used = "sfm";
  ViewGsdSummary& v = s.ortho.view_gsd;
  v.gsd_weight = 1;
  v.max_gsd_ratio = 2.5;
  v.reference_gsd_m = 0.04;
  v.cap_gsd_m = 0.1;
  v.seen_area_m2 = 20000;
  v.removed_area_m2 = 5000;
  v.removed_percent = 25;
  v.coarse_source_area_m2 = 300;
  v.coarse_source_percent = 2;
  const ReportFigures f = ComputeReportFigures(s, scene, "/tmp/m.tif");
  const nlohmann::json j = ReportJson(s, scene, "/tmp/m.tif", f, {});
  EXPECT_DOUBLE_EQ(j["view_gsd"]["removed_area_m2"].get<double>(), 5000);
  EXPECT_DOUBLE_EQ(j["view_gsd"]["removed_percent"].get<double>(), 25);
  EXPECT_DOUBLE_EQ(j["view_gsd"]["cap_gsd_m"].get<double>(), 0.1);
  EXPECT_DOUBLE_EQ(j["view_gsd"]["coarse_source_ratio"].get<double>(), 2);
  EXPECT_DOUBLE_EQ(j["view_gsd"]["coarse_source_percent"].get<double>(), 2);
  const std::string md = ReportMarkdown(s, scene, "/tmp/m.tif", f, {});
  EXPECT_NE(md.find("cap 2.50x = 0.1000 m left 5000 m² transparent (25.0 % of the 20000 m² seen)"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("output from views coarser than 2x the median: 300 m² (2.0 %)"),
            std::string::npos)
      << md;
  v.max_gsd_ratio = v.cap_gsd_m = 0;
  EXPECT_NE(ReportMarkdown(s, scene, "/tmp/m.tif", f, {}).find("no cap (--max-gsd-ratio 0)"),
            std::string::npos);
}

}  // namespace
}  // namespace evortho
