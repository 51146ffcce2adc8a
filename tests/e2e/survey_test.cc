// Split-merge survey end to end (issue 17): a simulated 3-line flight planned
// into 2 parts, each built with SfM onto the plan's grid, balanced, merged
// tile by tile and finished; compared with the simulator's truth and with
// the single build of the same frames on the same grid.
#include <cmath>
#include <cstdlib>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "eval/evaluation.h"
#include "io/geotiff.h"
#include "io/kalibr.h"
#include "pipeline/build.h"
#include "pipeline/survey_merge.h"
#include "pipeline/survey_part.h"
#include "pipeline/survey_plan.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

constexpr double kResolutionM = 0.25;

struct Fixture {
  testing::TempDir dir{"evortho_survey"};
  std::string frames, gnss, camera, plan_dir, merged, single;
  SurveyPlanOptions plan_options;
  SurveyPlanSummary plan;
  std::vector<SurveyPartSummary> parts;
  PartGains gains;
  FinishSummary finish;
  BuildSummary single_build;
};
Fixture* g = nullptr;

class SurveyE2eTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    g = new Fixture;
    SimulatorOptions so;
    ApplySimulatorPreset("tiny", &so);
    so.flight.num_lines = 3;
    so.flight.line_length_m = 60;
    so.flight.side_overlap = 0.6;
    so.rgb_rate_hz = 1.5;
    so.event_width = 32;  // events are not used: keep them cheap
    so.event_height = 24;
    so.event_window_s = 0.02;
    so.truth_frames = false;
    Simulate(so, g->dir.Join("seq"));
    g->frames = g->dir.Join("seq/rgb");
    g->gnss = g->dir.Join("seq/gnss.csv");
    g->camera = g->dir.Join("rgb_camera.yaml");
    KalibrCamera cam;
    cam.name = "cam0";
    cam.camera = SimRgbCamera(so);
    WriteKalibrCamchain(g->camera, {cam});

    SurveyPlanOptions& po = g->plan_options;
    po.num_parts = 2;
    po.overlap_m = 15;
    po.resolution_m = kResolutionM;
    po.tile_size_px = 128;
    po.input.gnss_path = g->gnss;
    po.input.camera_path = g->camera;
    g->plan_dir = g->dir.Join("plan");
    g->plan = PlanSurvey(po, g->frames, g->plan_dir);
  }
  // Parts, balance, tiles, finish and the single build, once per process
  // (ctest runs each test in its own: only the tests that need them pay).
  static void EnsureBuilt() {
    if (!g->parts.empty()) return;
    const SurveyPlanOptions& po = g->plan_options;
    for (int k = 0; k < 2; ++k)
      g->parts.push_back(BuildSurveyPart(SurveyPartOptions(), g->plan_dir, k));
    g->gains = BalanceParts(PartGainsOptions(), g->plan_dir);
    for (int t = 0; t < g->plan.plan.grid.num_tiles(); ++t)
      MergeTile(MergeTileOptions(), g->plan_dir, t);
    g->merged = g->dir.Join("merged.tif");
    g->finish = FinishSurvey(FinishOptions(), g->plan_dir, g->merged);

    // The single build of all frames on the same grid.
    BuildOptions bo;
    bo.input.gnss_path = g->gnss;
    bo.input.camera_path = g->camera;
    bo.ortho.tile_size = po.tile_size_px;
    const PlanGrid& pg = g->plan.plan.grid;
    bo.ortho.imposed_grid = {pg.epsg, pg.x0_m, pg.y0_m, pg.resolution_m, pg.width_px, pg.height_px};
    bo.write_report = false;
    g->single = g->dir.Join("single.tif");
    bo.work_dir = g->dir.Join("single.work");
    g->single_build = BuildMosaic(bo, g->frames, g->single);
  }
  static void TearDownTestSuite() {
    delete g;
    g = nullptr;
  }
};

// Both rasters as plan-grid windows (zero outside).
cv::Mat OnPlanGrid(const std::string& path, const PlanGrid& grid) {
  const GeoRaster r = GeoRaster::Open(path);
  const RasterInfo& info = r.info();
  const int col =
      static_cast<int>(std::lround((info.geotransform[0] - grid.x0_m) / grid.resolution_m));
  const int row =
      static_cast<int>(std::lround((grid.y0_m - info.geotransform[3]) / grid.resolution_m));
  cv::Mat out(grid.height_px, grid.width_px, CV_8UC4, cv::Scalar::all(0));
  const cv::Rect rect =
      cv::Rect(col, row, info.width, info.height) & cv::Rect(0, 0, grid.width_px, grid.height_px);
  r.ReadAll()(rect - cv::Point(col, row)).copyTo(out(rect));
  return out;
}

// PSNR of the gray values where both have alpha, within `mask` (empty = all).
double GrayPsnr(const cv::Mat& a, const cv::Mat& b, const cv::Mat& mask, int64_t* n_out) {
  double sse = 0;
  int64_t n = 0;
  for (int r = 0; r < a.rows; ++r)
    for (int c = 0; c < a.cols; ++c) {
      const cv::Vec4b pa = a.at<cv::Vec4b>(r, c), pb = b.at<cv::Vec4b>(r, c);
      if (pa[3] == 0 || pb[3] == 0 || (!mask.empty() && !mask.at<uchar>(r, c))) continue;
      const double ga = 0.114 * pa[0] + 0.587 * pa[1] + 0.299 * pa[2];
      const double gb = 0.114 * pb[0] + 0.587 * pb[1] + 0.299 * pb[2];
      sse += (ga - gb) * (ga - gb);
      ++n;
    }
  *n_out = n;
  return n == 0 ? 0 : 10 * std::log10(255.0 * 255.0 / std::max(1e-9, sse / n));
}

TEST_F(SurveyE2eTest, PlanSplitsWithOverlapAndIsDeterministic) {
  const SurveyPlan& p = g->plan.plan;
  ASSERT_EQ(p.parts.size(), 2u);
  EXPECT_EQ(p.parts[0].num_core_images + p.parts[1].num_core_images, p.num_images);
  // The overlap adds the other side's images near the cut to both parts.
  for (const PlanPart& part : p.parts)
    EXPECT_GT(static_cast<int>(part.images.size()), part.num_core_images);
  EXPECT_LT(static_cast<int>(p.parts[0].images.size()), p.num_images);
  // Planned again: byte-identical files.
  const std::string again = g->dir.Join("plan_again");
  PlanSurvey(g->plan_options, g->frames, again);
  EXPECT_EQ(testing::ReadTextFile(again + "/plan.json"),
            testing::ReadTextFile(g->plan_dir + "/plan.json"));
  for (int k = 0; k < 2; ++k)
    EXPECT_EQ(testing::ReadTextFile(PlanPartDir(again, k) + "/images.txt"),
              testing::ReadTextFile(PlanPartDir(g->plan_dir, k) + "/images.txt"));
}

TEST_F(SurveyE2eTest, PlanEdgeCasesAreClearErrors) {
  SurveyPlanOptions o = g->plan_options;
  o.num_parts = 1000;
  try {
    PlanSurvey(o, g->frames, g->dir.Join("too_many"));
    FAIL() << "more parts than images must throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "--parts");
    EXPECT_NE(std::string(e.what()).find("1000 parts"), std::string::npos) << e.what();
  }
  // Part size limit: every part within it, overlap included.
  o.num_parts = 0;
  o.max_images_per_part = 40;
  const SurveyPlanSummary s = PlanSurvey(o, g->frames, g->dir.Join("max40"));
  EXPECT_GE(s.plan.parts.size(), 3u);
  for (const PlanPart& part : s.plan.parts) EXPECT_LE(part.images.size(), 40u);
  // No GNSS: images only.
  const std::string bare = g->dir.Join("bare");
  fs::create_directories(bare);
  for (const char* name : {"000001.png", "000002.png", "000003.png"})
    fs::copy_file(g->frames + "/" + name, bare + "/" + name);
  o.input.gnss_path.clear();
  EXPECT_THROW(PlanSurvey(o, bare, g->dir.Join("bare_plan")), Error);
}

void CheckPartsAreBuiltOnThePlanGrid() {
  const PlanGrid& grid = g->plan.plan.grid;
  for (const SurveyPartSummary& s : g->parts) {
    EXPECT_EQ(s.build.mode_used, "sfm");
    EXPECT_GE(s.build.images_registered, s.num_images * 9 / 10);
    const RasterInfo info = ReadRasterInfo(s.mosaic_path);
    EXPECT_EQ(info.epsg, grid.epsg);
    EXPECT_DOUBLE_EQ(info.geotransform[1], grid.resolution_m);
    // Origin on a tile corner of the plan grid.
    const double tile_m = grid.tile_size_px * grid.resolution_m;
    const double tx = (info.geotransform[0] - grid.x0_m) / tile_m;
    const double ty = (grid.y0_m - info.geotransform[3]) / tile_m;
    EXPECT_NEAR(tx, std::round(tx), 1e-6);
    EXPECT_NEAR(ty, std::round(ty), 1e-6);
    EXPECT_TRUE(fs::exists(s.poses_path));
    EXPECT_TRUE(fs::exists(s.part_json_path));
  }
}

void CheckMergedMosaicIsOnTheGridCoversTheUnionAndMatchesTheTruth() {
  const PlanGrid& grid = g->plan.plan.grid;
  const RasterInfo info = ReadRasterInfo(g->merged);
  EXPECT_EQ(info.width, grid.width_px);
  EXPECT_EQ(info.height, grid.height_px);
  EXPECT_EQ(info.epsg, grid.epsg);
  EXPECT_DOUBLE_EQ(info.geotransform[0], grid.x0_m);
  EXPECT_DOUBLE_EQ(info.geotransform[3], grid.y0_m);
  const cv::Mat merged = OnPlanGrid(g->merged, grid), single = OnPlanGrid(g->single, grid);
  std::vector<cv::Mat> m, s;
  cv::split(merged, m);
  cv::split(single, s);
  const int covered_merged = cv::countNonZero(m[3]), covered_single = cv::countNonZero(s[3]);
  EXPECT_GE(covered_merged, 0.98 * covered_single);

  const EvalSummary em =
      EvaluateFiles(EvalOptions(), g->merged, g->dir.Join("seq/truth/world.tif"));
  const EvalSummary es =
      EvaluateFiles(EvalOptions(), g->single, g->dir.Join("seq/truth/world.tif"));
  ASSERT_TRUE(em.ok()) << em.reason;
  ASSERT_TRUE(es.ok()) << es.reason;
  ASSERT_GT(em.shifts.patches_used, 5);
  std::printf("merged: shift median %.3f m, PSNR %.2f dB; single: %.3f m, %.2f dB\n",
              em.shifts.median_m, em.metrics.psnr_gray_db, es.shifts.median_m,
              es.metrics.psnr_gray_db);
  EXPECT_LT(em.shifts.median_m, 3 * kResolutionM);
  EXPECT_LT(em.shifts.median_m, es.shifts.median_m + kResolutionM);
  EXPECT_GT(em.metrics.psnr_gray_db, es.metrics.psnr_gray_db - 1.0);
}

void CheckNoSeamStepAgainstTheSingleBuild() {
  const PlanGrid& grid = g->plan.plan.grid;
  const cv::Mat merged = OnPlanGrid(g->merged, grid), single = OnPlanGrid(g->single, grid);
  // The band of the cross-fade around the parts' common core border.
  const auto& c0 = g->plan.plan.parts[0].core_m;
  const auto& c1 = g->plan.plan.parts[1].core_m;
  cv::Mat band(grid.height_px, grid.width_px, CV_8U, cv::Scalar(0));
  const double half = 0.5 * 0.5 * g->plan.plan.overlap_m + 2 * kResolutionM;
  for (int r = 0; r < band.rows; ++r)
    for (int c = 0; c < band.cols; ++c) {
      const double e = grid.x0_m + (c + 0.5) * grid.resolution_m;
      const double n = grid.y0_m - (r + 0.5) * grid.resolution_m;
      const bool vertical_cut = std::isfinite(c0[2]) && c0[2] == c1[0];
      const double d = vertical_cut ? e - c0[2] : n - c0[3];
      band.at<uchar>(r, c) = std::abs(d) <= half;
    }
  int64_t n_all = 0, n_band = 0;
  const double psnr_all = GrayPsnr(merged, single, cv::Mat(), &n_all);
  const double psnr_band = GrayPsnr(merged, single, band, &n_band);
  std::printf("merged vs single: PSNR %.2f dB over %lld px, %.2f dB over %lld px at the cut\n",
              psnr_all, static_cast<long long>(n_all), psnr_band, static_cast<long long>(n_band));
  ASSERT_GT(n_band, 1000);
  EXPECT_GT(psnr_all, 30.0);  // 42 dB measured: the same frames, other poses
  EXPECT_GT(psnr_band, psnr_all - 3.0);
}

void CheckFinishReportsPartsAndSharedImages() {
  const FinishSummary& f = g->finish;
  ASSERT_EQ(f.parts.size(), 2u);
  for (const PartReport& p : f.parts) EXPECT_GT(p.images_registered, 0);
  EXPECT_GT(f.shared_pairs, 0);
  // RTK-grade simulated GNSS: the parts agree to decimetres at shared images.
  EXPECT_LT(f.shared_median_h_m, 0.3);
  EXPECT_TRUE(fs::exists(f.survey_json_path));
  EXPECT_EQ(g->gains.num_pairs, 1);
  EXPECT_LE(g->gains.max_step_after, g->gains.max_step_before + 1e-9);
}

TEST_F(SurveyE2eTest, PartsMergeOntoThePlanGridLikeTheSingleBuild) {
  EnsureBuilt();
  CheckPartsAreBuiltOnThePlanGrid();
  CheckMergedMosaicIsOnTheGridCoversTheUnionAndMatchesTheTruth();
  CheckNoSeamStepAgainstTheSingleBuild();
  CheckFinishReportsPartsAndSharedImages();
}

TEST_F(SurveyE2eTest, CliErrorsAreOneLineNamingTheOptionOrFile) {
  const std::string cli = testing::CliPath();
  std::string out;
  EXPECT_EQ(testing::RunCommand(cli + " plan " + g->frames + " --gnss " + g->gnss + " -o " +
                                    g->dir.Join("p_none") + " 2>&1",
                                &out),
            1);
  EXPECT_NE(out.find("--max-images"), std::string::npos) << out;
  // Never a plan folder inside the frames folder (the plan rewrites its folder).
  EXPECT_EQ(testing::RunCommand(cli + " plan " + g->frames + " --gnss " + g->gnss +
                                    " --parts 2 -o " + g->frames + "/plan 2>&1",
                                &out),
            1);
  EXPECT_NE(out.find("-o"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(g->frames + "/plan"));
  EXPECT_EQ(testing::RunCommand(cli + " build-part " + g->plan_dir + " 7 2>&1", &out), 1);
  EXPECT_NE(out.find("part 7 is not in the plan"), std::string::npos) << out;
  EXPECT_NE(out.find("plan.json"), std::string::npos) << out;
  // A plan whose tiles were never merged: finish names the first one.
  const std::string fresh = g->dir.Join("fresh_plan");
  PlanSurvey(g->plan_options, g->frames, fresh);
  EXPECT_EQ(
      testing::RunCommand(cli + " finish " + fresh + " -o " + g->dir.Join("f.tif") + " 2>&1", &out),
      1);
  EXPECT_NE(out.find("tile 0 is not merged"), std::string::npos) << out;
  EXPECT_EQ(testing::RunCommand(cli + " merge-tile " + fresh + " 0 2>&1", &out), 1);
  EXPECT_NE(out.find("part 0 is not built"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(g->dir.Join("f.tif")));
}

TEST_F(SurveyE2eTest, LocalRunnerAndSlurmScriptsRunTheSameSteps) {
  EnsureBuilt();
  // run-plan skips the built parts and redoes balance, tiles and finish:
  // the same pixels as the library calls above.
  const std::string out = g->dir.Join("run_plan.tif");
  std::string log;
  ASSERT_EQ(testing::RunCommand(testing::CliPath() + " -q run-plan " + g->plan_dir +
                                    " -j 2 --mosaic " + out + " 2>&1",
                                &log),
            0)
      << log;
  const cv::Mat a = GeoRaster::Open(out).ReadAll(), b = GeoRaster::Open(g->merged).ReadAll();
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0);

  SlurmScriptOptions so;
  so.evortho_path = testing::CliPath();
  so.output_path = g->dir.Join("slurm.tif");
  so.tiles_per_task = 4;
  const SlurmScriptSummary s = WriteSlurmScripts(so, g->plan_dir);
  EXPECT_EQ(s.part_tasks, 2);
  EXPECT_EQ(s.tile_tasks, (g->plan.plan.grid.num_tiles() + 3) / 4);
  for (const std::string& f : s.files)
    EXPECT_EQ(testing::RunCommand("bash -n '" + f + "'"), 0) << f;
  const std::string parts = testing::ReadTextFile(s.dir + "/parts.sbatch");
  EXPECT_NE(parts.find("#SBATCH --array=0-1"), std::string::npos);
  EXPECT_NE(parts.find("build-part"), std::string::npos);
  const std::string submit = testing::ReadTextFile(s.dir + "/submit.sh");
  EXPECT_NE(submit.find("--dependency=afterok:\"$parts\" balance.sbatch"), std::string::npos);
  EXPECT_NE(submit.find("--dependency=afterok:\"$tiles\" finish.sbatch"), std::string::npos);
  if (testing::RunCommand("command -v sbatch > /dev/null 2>&1") != 0)
    GTEST_SKIP() << "Slurm is not installed (apt-get install slurm-wlm munge): the scripts were "
                    "checked for syntax only, not submitted";
}

}  // namespace
}  // namespace evortho
