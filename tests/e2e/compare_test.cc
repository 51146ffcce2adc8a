// End to end: simulate the tiny preset, prepare RGB / event / fused frames,
// build and compare them against the true orthophoto, through the library
// and through `evortho eval` / `evortho compare`.
#include <filesystem>
#include <iomanip>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "io/image_io.h"
#include "pipeline/compare.h"
#include "pipeline/prepare.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

class CompareE2eTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new testing::TempDir("evortho_compare");
    SimulatorOptions so;
    ApplySimulatorPreset("tiny", &so);
    so.light = "day";
    Simulate(so, dir_->Join("seq"));
    PrepareOptions po;
    po.fusion_methods = {"mean"};
    Prepare(po, dir_->Join("seq"), dir_->Join("prep"));
    CompareOptions co;
    co.build.mode = BuildMode::kDirect;
    co.build.ortho.resolution_m = 0;  // median GSD
    summary_ = new CompareSummary(
        Compare(co, dir_->Join("prep"), dir_->Join("seq/truth/world.tif"), dir_->Join("cmp")));
  }
  static void TearDownTestSuite() {
    delete summary_;
    delete dir_;
  }
  static testing::TempDir* dir_;
  static CompareSummary* summary_;
};
testing::TempDir* CompareE2eTest::dir_ = nullptr;
CompareSummary* CompareE2eTest::summary_ = nullptr;

TEST_F(CompareE2eTest, EveryFramesFolderIsARow) {
  const auto& s = *summary_;
  ASSERT_EQ(s.rows.size(), 3u);
  EXPECT_EQ(s.rows[0].type, "RGB");
  EXPECT_EQ(s.rows[1].type, "Events");
  EXPECT_EQ(s.rows[2].type, "Fused mean");
  for (const auto& r : s.rows) {
    if (!r.ok) {
      EXPECT_FALSE(r.failure.empty());
      continue;
    }
    EXPECT_TRUE(fs::exists(r.mosaic_path));
    EXPECT_GT(r.frames_registered, 0);
    const auto& m = r.eval.metrics;
    EXPECT_GT(m.coverage, 0.05) << r.type;
    EXPECT_LE(m.coverage, 1.0);
    EXPECT_GE(m.ssim, -1.0);
    EXPECT_LE(m.ssim, 1.0);
    EXPECT_GT(m.nonzero_pixels, 0);
  }
}

TEST_F(CompareE2eTest, RgbDayMosaicMatchesTheTruth) {
  const auto& r = summary_->rows[0];
  ASSERT_TRUE(r.ok) << r.failure;
  // Day RGB over the true orthophoto: clearly related, geometrically close.
  EXPECT_GT(r.eval.metrics.psnr_color_db, 12.0);
  EXPECT_GT(r.eval.metrics.ssim, 0.2);
  ASSERT_GT(r.eval.shifts.patches_used, 0);
  EXPECT_LT(r.eval.shifts.median_m, 1.0);
}

TEST_F(CompareE2eTest, TablesAndFigureAreWritten) {
  const auto& s = *summary_;
  const std::string md = testing::ReadTextFile(s.markdown_path);
  EXPECT_NE(md.find("| Sequence | Type | PSNR Color [dB] | PSNR Gray [dB] | SSIM | "
                    "Non-zero pixels [M] |"),
            std::string::npos);
  EXPECT_NE(md.find("**"), std::string::npos);  // a best value in bold
  // Absolute geometry beside the seeds' metrics: the scale of the
  // reference -> mosaic similarity and the median shift before any fit.
  EXPECT_NE(md.find("| Absolute median shift (patches matched) | Scale (ppm) |"), std::string::npos)
      << md;
  const std::string csv = testing::ReadTextFile(s.csv_path);
  EXPECT_EQ(csv.rfind("Sequence,Type,PSNR Color [dB]", 0), 0u) << csv;
  EXPECT_NE(csv.find("Absolute median shift [m],Scale,Scale [ppm],Rotation [deg]"),
            std::string::npos)
      << csv;
  const auto j = nlohmann::json::parse(testing::ReadTextFile(s.json_path));
  ASSERT_EQ(j["rows"].size(), 3u);
  EXPECT_EQ(j["rows"][0]["type"], "RGB");
  const auto& rgb = s.rows[0];
  if (rgb.ok && rgb.eval.similarity.fitted) {
    // Direct georeferencing of the tiny flight: the right scale within 3 %.
    EXPECT_NEAR(j["rows"][0]["scale"].get<double>(), 1.0, 0.03);
    std::ostringstream cell;
    cell << std::fixed << std::setprecision(5) << rgb.eval.similarity.scale << " ("
         << std::setprecision(0) << rgb.eval.similarity.scale_ppm << ") |";
    EXPECT_NE(md.find(cell.str()), std::string::npos) << md;
  }
  const cv::Mat fig = ReadImage(s.figure_path);
  EXPECT_GT(fig.cols, 4 * 64);  // reference + 3 columns
  EXPECT_GT(s.detail.area(), 0);
}

TEST_F(CompareE2eTest, EvalCliAgreesWithTheLibrary) {
  const auto& r = summary_->rows[0];
  ASSERT_TRUE(r.ok) << r.failure;
  const std::string json = dir_->Join("eval_rgb_cli.json");
  std::string out;
  const int rc = testing::RunCommand(testing::CliPath() + " eval " + r.mosaic_path +
                                         " --reference " + dir_->Join("seq/truth/world.tif") +
                                         " --json " + json + " --diff " + dir_->Join("d.png"),
                                     &out);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("PSNR colour [dB]"), std::string::npos) << out;
  const auto j = nlohmann::json::parse(testing::ReadTextFile(json));
  EXPECT_EQ(j["status"], "ok");
  EXPECT_EQ(j["registration"]["method"], "geo");
  EXPECT_NEAR(j["metrics"]["psnr_color_db"].get<double>(), r.eval.metrics.psnr_color_db, 1e-9);
  EXPECT_TRUE(fs::exists(dir_->Join("d.png")));
}

TEST_F(CompareE2eTest, EvalCliReportsRegistrationFailureAsAResult) {
  // A flat image has no features: --auto fails, reported, exit 0.
  const cv::Mat flat(200, 200, CV_8UC3, cv::Scalar(90, 90, 90));
  WriteImageAtomic(dir_->Join("flat.png"), flat);
  const std::string json = dir_->Join("fail.json");
  std::string out;
  const int rc =
      testing::RunCommand(testing::CliPath() + " eval " + dir_->Join("flat.png") + " --reference " +
                              dir_->Join("seq/truth/world.tif") + " --auto --json " + json,
                          &out);
  EXPECT_EQ(rc, 0) << out;
  const auto j = nlohmann::json::parse(testing::ReadTextFile(json));
  EXPECT_EQ(j["status"], "registration_failed");
  EXPECT_FALSE(j["reason"].get<std::string>().empty());
}

}  // namespace
}  // namespace evortho
