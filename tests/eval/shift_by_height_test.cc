// Local shifts split by a reference DSM (eval/evaluation.h).
#include <cmath>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "eval/evaluation.h"
#include "io/geotiff.h"
#include "tests/ortho/colour_texture.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::ColourNoiseTexture;

// A 512 px reference whose "roof" square [128, 384)^2 is displaced by
// (3, 2) px in the mosaic (relief displacement), the ground not at all.
struct RoofCase {
  cv::Mat reference, mosaic, heights;
  cv::Rect roof{128, 128, 256, 256};
};

RoofCase MakeRoofCase() {
  RoofCase rc;
  rc.reference = ColourNoiseTexture({512, 512}, 11);
  rc.mosaic = rc.reference.clone();
  const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, 3, 0, 1, 2);
  cv::Mat moved;
  cv::warpAffine(rc.reference, moved, shift, rc.reference.size(), cv::INTER_LINEAR,
                 cv::BORDER_REFLECT);
  moved(rc.roof).copyTo(rc.mosaic(rc.roof));
  rc.heights = cv::Mat(512, 512, CV_64F, cv::Scalar(100.0));
  rc.heights(rc.roof).setTo(108.0);
  return rc;
}

TEST(ShiftByHeight, RoofPatchesCarryTheRoofShiftGroundPatchesNone) {
  const RoofCase rc = MakeRoofCase();
  LocalShiftOptions o;
  const GeoTransform gt = {500000.0, 0.05, 0, 4000000.0, 0, -0.05};
  const HeightShiftStats hs =
      MeasureLocalShiftsByHeight(o, rc.reference, {}, rc.mosaic, {}, rc.heights, 1.0, &gt);
  ASSERT_TRUE(hs.measured);
  EXPECT_DOUBLE_EQ(hs.ground_m, 100.0);         // 75 % of the area is ground
  EXPECT_EQ(hs.elevated.patches_textured, 16);  // 4 x 4 patches of 64 px on the roof
  EXPECT_EQ(hs.rest.patches_textured, 64 - 16);
  ASSERT_GT(hs.elevated.patches_used, 12);
  EXPECT_NEAR(hs.elevated.median_px, std::hypot(3.0, 2.0), 0.1);
  EXPECT_NEAR(hs.elevated.median_m, 0.05 * std::hypot(3.0, 2.0), 0.005);
  ASSERT_GT(hs.rest.patches_used, 40);
  EXPECT_LT(hs.rest.median_px, 0.05);
  EXPECT_EQ(hs.patches_no_height, 0);
  // The overall figure is the unsplit measurement.
  const LocalShiftStats all = MeasureLocalShifts(o, rc.reference, {}, rc.mosaic, {}, &gt);
  EXPECT_EQ(all.patches_textured, 64);
  EXPECT_LT(all.median_px, 0.05);  // three quarters are ground
}

TEST(ShiftByHeight, EvaluateFilesWithAReferenceDsm) {
  testing::TempDir dir;
  const RoofCase rc = MakeRoofCase();
  const GeoTransform gt = {500000.0, 0.05, 0, 4000000.0, 0, -0.05};
  GeoTiffWriterOptions wo;
  wo.alpha = false;
  WriteGeoTiff(dir.Join("ref.tif"), rc.reference, gt, "EPSG:32633", wo);
  WriteGeoTiff(dir.Join("mosaic.tif"), rc.mosaic, gt, "EPSG:32633", wo);
  // The DSM at 0.2 m cells (4x coarser than the reference), Float32.
  cv::Mat h;
  cv::resize(rc.heights, h, {128, 128}, 0, 0, cv::INTER_AREA);
  cv::Mat hf;
  h.convertTo(hf, CV_32F);
  WriteGeoTiff(dir.Join("dsm.tif"), hf, {500000.0, 0.2, 0, 4000000.0, 0, -0.2}, "EPSG:32633", wo);
  EvalOptions o;
  o.dsm_ref_path = dir.Join("dsm.tif");
  const EvalSummary s = EvaluateFiles(o, dir.Join("mosaic.tif"), dir.Join("ref.tif"));
  ASSERT_TRUE(s.ok()) << s.reason;
  ASSERT_TRUE(s.shifts_by_height.measured);
  EXPECT_EQ(s.shifts_by_height.elevated.patches_textured, 16);
  EXPECT_NEAR(s.shifts_by_height.elevated.median_m, 0.05 * std::hypot(3.0, 2.0), 0.005);
  const nlohmann::json j = EvalSummaryToJson(s);
  EXPECT_EQ(j["local_shifts_by_height"]["elevated"]["patches_textured"], 16);
  EXPECT_NE(EvalSummaryText(s).find("elevated: "), std::string::npos);
  // A DSM that does not cover the reference is a data error.
  WriteGeoTiff(dir.Join("far.tif"), hf, {600000.0, 0.2, 0, 4000000.0, 0, -0.2}, "EPSG:32633", wo);
  o.dsm_ref_path = dir.Join("far.tif");
  EXPECT_THROW(EvaluateFiles(o, dir.Join("mosaic.tif"), dir.Join("ref.tif")), Error);
}

}  // namespace
}  // namespace evortho
