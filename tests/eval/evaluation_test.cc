#include "eval/evaluation.h"

#include <cmath>
#include <filesystem>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "io/geotiff.h"
#include "io/image_io.h"
#include "tests/ortho/colour_texture.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::ColourNoiseTexture;

TEST(EvaluationTest, IdenticalSameGridIsPerfect) {
  const cv::Mat img = ColourNoiseTexture({128, 96}, 1);
  EvalOptions o;
  o.method_given = true;
  o.registration.method = RegistrationMethod::kSameGrid;
  const EvalSummary s = Evaluate(o, MakeEvalRaster(img), MakeEvalRaster(img));
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_TRUE(std::isinf(s.metrics.psnr_color_db));
  EXPECT_NEAR(s.metrics.ssim, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.metrics.coverage, 1.0);
  EXPECT_EQ(s.metrics.nonzero_pixels, 128 * 96);
  EXPECT_GT(s.shifts.patches_used, 0);
  EXPECT_NEAR(s.shifts.median_px, 0.0, 1e-3);
  const nlohmann::json j = EvalSummaryToJson(s);
  EXPECT_EQ(j["status"], "ok");
  EXPECT_TRUE(j["metrics"]["psnr_color_db"].is_null());  // +inf is not JSON
}

TEST(EvaluationTest, GrayMosaicAgainstColourReference) {
  // BGR (10, 20, 30) vs gray 20 expanded to (20, 20, 20): channel errors
  // 10, 0, 10 -> MSE 200/3. Reference gray = round(0.114*10 + 0.587*20 +
  // 0.299*30) = 22 -> gray MSE 4.
  const cv::Mat ref(20, 20, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat mos(20, 20, CV_8UC1, cv::Scalar(20));
  EvalOptions o;
  o.method_given = true;
  o.registration.method = RegistrationMethod::kSameGrid;
  const EvalSummary s = Evaluate(o, MakeEvalRaster(mos), MakeEvalRaster(ref));
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_DOUBLE_EQ(s.metrics.mse_color, 200.0 / 3.0);
  EXPECT_DOUBLE_EQ(s.metrics.mse_gray, 4.0);
}

TEST(EvaluationTest, PhaseCorrelationSignIsMosaicDisplacement) {
  const cv::Mat ref = ColourNoiseTexture({256, 256}, 2);
  // The mosaic shows every feature 3 px right and 2 px down of the reference.
  cv::Mat mos;
  const cv::Mat t = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 2);
  cv::warpAffine(ref, mos, t, ref.size());
  cv::Mat valid(ref.size(), CV_8U, cv::Scalar(255));
  valid(cv::Rect(0, 0, 256, 2)).setTo(0);
  valid(cv::Rect(0, 0, 3, 256)).setTo(0);
  const LocalShiftStats st = MeasureLocalShifts(LocalShiftOptions(), ref, {}, mos, valid, nullptr);
  ASSERT_GT(st.patches_used, 5);
  EXPECT_NEAR(st.mean_dx_px, 3.0, 0.05);
  EXPECT_NEAR(st.mean_dy_px, 2.0, 0.05);
  EXPECT_NEAR(st.median_px, std::hypot(3.0, 2.0), 0.05);
}

// The seeds' check: a mosaic shifted by a known amount, registered through
// the georeferencing, reports that shift (within 1 cm).
TEST(EvaluationTest, GeoReportsKnownShiftInMetres) {
  testing::TempDir dir;
  const double gsd = 0.02;
  const cv::Mat ref = ColourNoiseTexture({320, 256}, 3);
  const GeoTransform ref_gt = {500000.0, gsd, 0, 4000000.0, 0, -gsd};
  GeoTiffWriterOptions wo;
  wo.alpha = false;
  WriteGeoTiff(dir.Join("ref.tif"), ref, ref_gt, "EPSG:32633", wo);

  // Mosaic at 1 cm/px (2x upsampled) placed 7 cm east and 5 cm south of the
  // truth, with a transparent strip (alpha 0) on the left.
  cv::Mat up;
  cv::resize(ref, up, {640, 512}, 0, 0, cv::INTER_CUBIC);
  cv::Mat alpha(up.size(), CV_8U, cv::Scalar(255));
  alpha(cv::Rect(0, 0, 64, 512)).setTo(0);
  cv::Mat bgra;
  cv::merge(std::vector<cv::Mat>{up, alpha}, bgra);
  const GeoTransform mos_gt = {500000.0 + 0.07, 0.01, 0, 4000000.0 - 0.05, 0, -0.01};
  wo.alpha = true;
  WriteGeoTiff(dir.Join("mosaic.tif"), bgra, mos_gt, "EPSG:32633", wo);

  EvalOptions o;
  o.diff_path = dir.Join("diff.png");
  const EvalSummary s = EvaluateFiles(o, dir.Join("mosaic.tif"), dir.Join("ref.tif"));
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_EQ(s.method, RegistrationMethod::kGeo);
  EXPECT_EQ(s.mosaic_decimation, 2);
  EXPECT_NEAR(s.reference_gsd_m, gsd, 1e-12);
  ASSERT_TRUE(s.shifts.metric);
  ASSERT_GT(s.shifts.patches_used, 5);
  EXPECT_NEAR(s.shifts.mean_east_m, 0.07, 0.01);
  EXPECT_NEAR(s.shifts.mean_north_m, -0.05, 0.01);
  EXPECT_NEAR(s.shifts.median_m, std::hypot(0.07, 0.05), 0.01);
  // Coverage: the shifted mosaic misses a 7 cm strip on the west (transparent
  // 32 cm strip) and 5 cm on the north, of a 6.4 m x 5.12 m reference.
  const double expected = (6.40 - 0.07 - 0.64) * (5.12 - 0.05) / (6.40 * 5.12);
  EXPECT_NEAR(s.metrics.coverage, expected, 0.01);
  const cv::Mat diff = ReadImage(dir.Join("diff.png"));
  EXPECT_EQ(diff.rows, 256 + 28 + 8);
  EXPECT_EQ(diff.cols, 8 + 3 * (320 + 8));
  const nlohmann::json j = EvalSummaryToJson(s);
  EXPECT_NEAR(j["local_shifts"]["mean_east_m"].get<double>(), 0.07, 0.01);
}

// A mosaic that is the reference scaled by `scale` and rotated by
// `rotation_deg` about the reference centre c0 and moved by t0 (map
// coordinates: p_mosaic = c0 + t0 + s R (p_ref - c0)), written as a
// georeferenced GeoTIFF on a larger grid; eval --geo must report that
// similarity, not only a shift field.
struct SimilarityCase {
  double scale, rotation_deg, t0_east_m, t0_north_m;
  int ref_px;
};

EvalSummary EvaluateSimilarMosaic(const SimilarityCase& k, testing::TempDir* dir) {
  const double gsd = 0.02;
  const int margin = k.ref_px / 4, world_px = k.ref_px + 2 * margin;
  const cv::Mat world = ColourNoiseTexture({world_px, world_px}, 7);
  const GeoTransform world_gt = {500000.0, gsd, 0, 4000000.0, 0, -gsd};
  const GeoTransform ref_gt = {500000.0 + margin * gsd, gsd, 0, 4000000.0 - margin * gsd, 0, -gsd};
  GeoTiffWriterOptions wo;
  wo.alpha = false;
  WriteGeoTiff(dir->Join("ref.tif"), world(cv::Rect(margin, margin, k.ref_px, k.ref_px)), ref_gt,
               "EPSG:32633", wo);
  // Mosaic grid = world grid: mosaic pixel (OpenCV centre coordinates) ->
  // map M -> world point X = S^-1(M) -> world pixel.
  const double c0x = ref_gt[0] + gsd * k.ref_px / 2, c0y = ref_gt[3] - gsd * k.ref_px / 2;
  const double th = k.rotation_deg * M_PI / 180, cs = std::cos(th), sn = std::sin(th);
  cv::Mat map_x(world.size(), CV_32F), map_y(world.size(), CV_32F);
  for (int v = 0; v < world_px; ++v)
    for (int u = 0; u < world_px; ++u) {
      const double mx = world_gt[0] + gsd * (u + 0.5) - c0x - k.t0_east_m;
      const double my = world_gt[3] - gsd * (v + 0.5) - c0y - k.t0_north_m;
      const double xx = (cs * mx + sn * my) / k.scale + c0x;  // R^T (M - c0 - t0) / s + c0
      const double xy = (-sn * mx + cs * my) / k.scale + c0y;
      map_x.at<float>(v, u) = float((xx - world_gt[0]) / gsd - 0.5);
      map_y.at<float>(v, u) = float((world_gt[3] - xy) / gsd - 0.5);
    }
  cv::Mat mos, alpha;
  cv::remap(world, mos, map_x, map_y, cv::INTER_CUBIC, cv::BORDER_CONSTANT);
  cv::remap(cv::Mat(world.size(), CV_8U, cv::Scalar(255)), alpha, map_x, map_y, cv::INTER_NEAREST,
            cv::BORDER_CONSTANT, cv::Scalar(0));
  cv::Mat bgra;
  cv::merge(std::vector<cv::Mat>{mos, alpha}, bgra);
  wo.alpha = true;
  WriteGeoTiff(dir->Join("mosaic.tif"), bgra, world_gt, "EPSG:32633", wo);
  EvalOptions o;
  o.method_given = true;
  o.registration.method = RegistrationMethod::kGeo;
  return EvaluateFiles(o, dir->Join("mosaic.tif"), dir->Join("ref.tif"));
}

void ExpectSimilarity(const SimilarityCase& k, const EvalSummary& s, double tol_ppm) {
  ASSERT_TRUE(s.ok()) << s.reason;
  const GlobalSimilarity& g = s.similarity;
  ASSERT_TRUE(g.fitted);
  ASSERT_TRUE(g.metric);
  EXPECT_GT(g.points_used, 20);
  EXPECT_NEAR(g.scale, k.scale, tol_ppm * 1e-6);
  EXPECT_NEAR(g.scale_ppm, (k.scale - 1) * 1e6, tol_ppm);
  EXPECT_NEAR(g.rotation_deg, k.rotation_deg, 0.02);
  // Translation at the reported centroid c: t0 + (s R - I)(c - c0).
  const double gsd = 0.02, margin = k.ref_px / 4;
  const double c0x = 500000.0 + gsd * (margin + k.ref_px / 2.0);
  const double c0y = 4000000.0 - gsd * (margin + k.ref_px / 2.0);
  const double th = k.rotation_deg * M_PI / 180;
  const double dx = g.centroid_east_m - c0x, dy = g.centroid_north_m - c0y;
  const double ex = k.t0_east_m + k.scale * (std::cos(th) * dx - std::sin(th) * dy) - dx;
  const double ey = k.t0_north_m + k.scale * (std::sin(th) * dx + std::cos(th) * dy) - dy;
  EXPECT_NEAR(g.translation_east_m, ex, 0.004);  // 0.2 px
  EXPECT_NEAR(g.translation_north_m, ey, 0.004);
  EXPECT_LT(g.residual_rms_px, 0.2);
  if (g.levels.size() == 1) {
    EXPECT_NEAR(g.absolute_median_shift_m, s.shifts.median_m, 1e-12);
  }
  const nlohmann::json j = EvalSummaryToJson(s);
  EXPECT_NEAR(j["similarity"]["scale_ppm"].get<double>(), g.scale_ppm, 1e-9);
  EXPECT_NEAR(j["similarity"]["rotation_deg"].get<double>(), g.rotation_deg, 1e-12);
  EXPECT_TRUE(j["similarity"].contains("translation_east_m"));
  EXPECT_TRUE(j["similarity"].contains("residual_rms_m"));
  EXPECT_TRUE(j["similarity"].contains("absolute_median_shift_m"));
  const std::string text = EvalSummaryText(s);
  EXPECT_NE(text.find("Reference -> mosaic similarity"), std::string::npos) << text;
  EXPECT_NE(text.find("median shift before any fit"), std::string::npos) << text;
}

TEST(EvaluationTest, GeoReportsScaleRotationAndTranslation) {
  testing::TempDir dir;
  const SimilarityCase k{1.02, 0.8, 0.06, -0.04, 640};
  const EvalSummary s = EvaluateSimilarMosaic(k, &dir);
  ExpectSimilarity(k, s, 100);
}

// The issue-15 mosaic: 11.5 % too small. Tens of pixels at the edges, beyond
// the local shifts' quarter patch: found coarse to fine.
TEST(EvaluationTest, GeoFindsALargeScaleErrorCoarseToFine) {
  testing::TempDir dir;
  const SimilarityCase k{0.885, 0.8, 0.10, 0.05, 1024};
  const EvalSummary s = EvaluateSimilarMosaic(k, &dir);
  ExpectSimilarity(k, s, 300);
  EXPECT_GT(s.similarity.levels.size(), 1u);
  // The whole displacement: ~11.5 % of the distance from the centre (the
  // median distance of the patches from the centre of the 20 x 20 m
  // reference is ~7 m: 0.83 m measured), which the plain shift field (a
  // quarter patch, 0.32 m at most; it reads 6 cm) cannot see.
  EXPECT_GT(s.similarity.absolute_median_shift_m, 0.6);
  EXPECT_GT(s.similarity.absolute_median_shift_m, 3 * s.shifts.median_m);
}

// A 16-bit pair is compared on the reference's value range, not by 1/257
// (which would squeeze a thermal range of 4000 into 16 levels and hide the
// error); a 16-bit mosaic beside an 8-bit reference is divided by 257.
TEST(EvaluationTest, SixteenBitMosaicsAreComparedOnTheReferenceScale) {
  testing::TempDir dir;
  cv::Mat gray8;
  cv::cvtColor(ColourNoiseTexture({256, 256}, 4), gray8, cv::COLOR_BGR2GRAY);
  cv::Mat ref16, mos16;
  gray8.convertTo(ref16, CV_16U, 4000.0 / 255.0, 20000.0);  // thermal-like 20000..24000
  ref16.convertTo(mos16, CV_16U, 1.0, 40.0);                // 1 % of the range too warm
  const GeoTransform gt = {500000.0, 0.05, 0, 4000000.0, 0, -0.05};
  GeoTiffWriterOptions wo;
  wo.alpha = false;
  WriteGeoTiff(dir.Join("ref16.tif"), ref16, gt, "EPSG:32633", wo);
  WriteGeoTiff(dir.Join("ref8.tif"), gray8, gt, "EPSG:32633", wo);
  wo.alpha = true;
  const cv::Mat alpha(mos16.size(), CV_16U, cv::Scalar(65535));
  cv::Mat mos_a;
  cv::merge(std::vector<cv::Mat>{mos16, alpha}, mos_a);
  WriteGeoTiff(dir.Join("mos16.tif"), mos_a, gt, "EPSG:32633", wo);
  cv::Mat same_a;  // 257 x the 8-bit reference
  cv::Mat same16;
  gray8.convertTo(same16, CV_16U, 257.0);
  cv::merge(std::vector<cv::Mat>{same16, alpha}, same_a);
  WriteGeoTiff(dir.Join("same16.tif"), same_a, gt, "EPSG:32633", wo);

  const EvalSummary s = EvaluateFiles(EvalOptions(), dir.Join("mos16.tif"), dir.Join("ref16.tif"));
  ASSERT_TRUE(s.ok()) << s.reason;
  EXPECT_NE(s.value_scale.find("reference's range"), std::string::npos) << s.value_scale;
  EXPECT_DOUBLE_EQ(s.metrics.coverage, 1.0);
  // The step of 40 in levels of the reference's range: MSE ~ step^2 (the
  // brightest pixels clamp at 255, rounding adds up to ~1/6).
  double lo = 0, hi = 0;
  cv::minMaxLoc(ref16, &lo, &hi);
  const double step = 40 * 255.0 / (hi - lo);
  EXPECT_GT(step, 2.0);  // vs 40 / 257 = 0.16 levels at 1/257
  EXPECT_GT(s.metrics.mse_gray, 0.8 * step * step);
  EXPECT_LT(s.metrics.mse_gray, 1.1 * step * step + 0.5);
  EXPECT_EQ(EvalSummaryToJson(s)["value_scale"], s.value_scale);

  const EvalSummary t = EvaluateFiles(EvalOptions(), dir.Join("same16.tif"), dir.Join("ref8.tif"));
  ASSERT_TRUE(t.ok()) << t.reason;
  EXPECT_NE(t.value_scale.find("/ 257"), std::string::npos) << t.value_scale;
  EXPECT_DOUBLE_EQ(t.metrics.mse_gray, 0.0);
}

TEST(EvaluationTest, NoOverlapIsARegistrationFailure) {
  testing::TempDir dir;
  const cv::Mat img = ColourNoiseTexture({64, 64}, 4);
  GeoTiffWriterOptions wo;
  wo.alpha = false;
  WriteGeoTiff(dir.Join("a.tif"), img, {500000.0, 0.1, 0, 4000000.0, 0, -0.1}, "EPSG:32633", wo);
  WriteGeoTiff(dir.Join("b.tif"), img, {600000.0, 0.1, 0, 4000000.0, 0, -0.1}, "EPSG:32633", wo);
  const EvalSummary s = EvaluateFiles(EvalOptions(), dir.Join("a.tif"), dir.Join("b.tif"));
  EXPECT_EQ(s.status, "registration_failed");
  EXPECT_NE(s.reason.find("overlap"), std::string::npos);
  EXPECT_EQ(EvalSummaryToJson(s)["status"], "registration_failed");
}

TEST(EvaluationTest, MostTexturedRegionFindsTheTexture) {
  cv::Mat img(400, 600, CV_8UC3, cv::Scalar::all(128));
  ColourNoiseTexture({100, 100}, 5).copyTo(img(cv::Rect(420, 250, 100, 100)));
  const cv::Rect r = MostTexturedRegion(img, {}, 100);
  EXPECT_EQ(r.size(), cv::Size(100, 100));
  EXPECT_GT((r & cv::Rect(420, 250, 100, 100)).area(), 5000);
}

}  // namespace
}  // namespace evortho
