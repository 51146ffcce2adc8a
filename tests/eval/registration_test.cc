#include "eval/registration.h"

#include <random>

#include <gtest/gtest.h>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

Eigen::Matrix3d KnownWarp() {
  Eigen::Matrix3d h;
  // Rotation ~6 deg, scale 0.93, shift, mild perspective.
  h << 0.925, -0.098, 35.0, 0.101, 0.921, -12.0, 2.0e-5, -1.5e-5, 1.0;
  return h;
}

std::vector<PointPair> PairsFor(const Eigen::Matrix3d& h,
                                const std::vector<Eigen::Vector2d>& mosaic) {
  std::vector<PointPair> out;
  for (size_t i = 0; i < mosaic.size(); ++i) {
    PointPair p;
    p.mosaic_px = mosaic[i];
    // Rounded to 0.01 px like a clicked points file.
    const Eigen::Vector2d r = ApplyHomography(h, mosaic[i]);
    p.reference_px = {std::round(r.x() * 100) / 100, std::round(r.y() * 100) / 100};
    p.line = int(i) + 2;
    out.push_back(p);
  }
  return out;
}

TEST(RegistrationTest, FivePointsRecoverKnownWarp) {
  const Eigen::Matrix3d h = KnownWarp();
  const auto pairs = PairsFor(h, {{40, 30}, {950, 60}, {900, 700}, {70, 720}, {480, 400}});
  const HomographyFit fit = FitHomographyDlt(pairs, "test");
  double worst = 0;
  for (int y = 0; y <= 750; y += 50)
    for (int x = 0; x <= 1000; x += 50) {
      const Eigen::Vector2d p(x, y);
      worst = std::max(
          worst, (ApplyHomography(fit.reference_from_mosaic, p) - ApplyHomography(h, p)).norm());
    }
  EXPECT_LT(worst, 0.1);
  ASSERT_EQ(fit.residuals.size(), 5u);
  for (const auto& r : fit.residuals) {
    EXPECT_LT(r.residual_px, 0.05);
    EXPECT_FALSE(r.suspect);
  }
}

TEST(RegistrationTest, PointOffBy20PxIsNamed) {
  const Eigen::Matrix3d h = KnownWarp();
  auto pairs = PairsFor(
      h,
      {{40, 30}, {950, 60}, {900, 700}, {70, 720}, {480, 400}, {300, 150}, {700, 520}, {200, 600}});
  pairs[5].reference_px += Eigen::Vector2d(12, -16);  // 20 px off
  const HomographyFit fit = FitHomographyDlt(pairs, "test");
  for (const auto& r : fit.residuals) {
    if (r.index == 5) {
      EXPECT_TRUE(r.suspect);
      EXPECT_NEAR(r.leave_one_out_px, 20.0, 0.1);
      EXPECT_EQ(r.line, 7);
    } else {
      EXPECT_FALSE(r.suspect) << "point " << r.index;
    }
  }
}

TEST(RegistrationTest, TooFewOrDegeneratePointsAreErrors) {
  const Eigen::Matrix3d h = KnownWarp();
  EXPECT_THROW(FitHomographyDlt(PairsFor(h, {{0, 0}, {100, 0}, {0, 100}}), "p.csv"), Error);
  // Duplicates are not usable: 5 pairs, 3 distinct.
  EXPECT_THROW(
      FitHomographyDlt(PairsFor(h, {{0, 0}, {100, 0}, {0, 100}, {0, 0}, {100, 0}}), "p.csv"),
      Error);
  // All collinear.
  try {
    FitHomographyDlt(PairsFor(h, {{0, 0}, {10, 10}, {20, 20}, {30, 30}, {50, 50}}), "p.csv");
    FAIL() << "collinear points accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("collinear"), std::string::npos) << e.what();
    EXPECT_EQ(e.file(), "p.csv");
  }
  // Four points, three of them collinear.
  EXPECT_THROW(FitHomographyDlt(PairsFor(h, {{0, 0}, {50, 0}, {100, 0}, {30, 80}}), "p.csv"),
               Error);
}

TEST(RegistrationTest, PointsFileInPixelsAndMapUnits) {
  testing::TempDir dir;
  testing::WriteTextFile(dir.Join("px.csv"),
                         "# clicked in QGIS\nmosaic_x,mosaic_y,ref_x,ref_y\n1,2,3,4\n5.5,6,7,8\n");
  const auto px = ReadPointPairs(dir.Join("px.csv"), false, nullptr, nullptr);
  ASSERT_EQ(px.size(), 2u);
  EXPECT_EQ(px[1].mosaic_px, Eigen::Vector2d(5.5, 6));
  EXPECT_EQ(px[1].reference_px, Eigen::Vector2d(7, 8));
  EXPECT_EQ(px[1].line, 4);
  // Map units: GDAL corner coordinates -> OpenCV centre convention.
  RasterInfo mi, ri;
  mi.has_geotransform = ri.has_geotransform = true;
  mi.geotransform = {500000.0, 0.1, 0, 4000000.0, 0, -0.1};
  ri.geotransform = {499990.0, 0.5, 0, 4000010.0, 0, -0.5};
  testing::WriteTextFile(dir.Join("map.csv"), "500001.05,3999998.95,500001.05,3999998.95\n");
  const auto mp = ReadPointPairs(dir.Join("map.csv"), true, &mi, &ri);
  ASSERT_EQ(mp.size(), 1u);
  EXPECT_NEAR(mp[0].mosaic_px.x(), 10.0, 1e-6);
  EXPECT_NEAR(mp[0].mosaic_px.y(), 10.0, 1e-6);
  EXPECT_NEAR(mp[0].reference_px.x(), 22.1 - 0.5, 1e-6);
  EXPECT_NEAR(mp[0].reference_px.y(), 22.1 - 0.5, 1e-6);
  // A bad line is an error naming file and line.
  testing::WriteTextFile(dir.Join("bad.csv"), "1,2,3,4\n1,2,x,4\n");
  try {
    ReadPointPairs(dir.Join("bad.csv"), false, nullptr, nullptr);
    FAIL() << "bad line accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "line 2");
  }
}

// Multi-scale random texture (deterministic).
cv::Mat Texture(cv::Size size, unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat acc = cv::Mat::zeros(size, CV_32F);
  for (double sigma : {1.5, 4.0, 12.0}) {
    cv::Mat n(size, CV_32F);
    rng.fill(n, cv::RNG::NORMAL, 0, 1);
    cv::GaussianBlur(n, n, {0, 0}, sigma);
    cv::normalize(n, n, 0, 1, cv::NORM_MINMAX);
    acc += n;
  }
  cv::Mat out;
  cv::normalize(acc, acc, 0, 255, cv::NORM_MINMAX);
  acc.convertTo(out, CV_8U);
  return out;
}

TEST(RegistrationTest, AutoRecoversKnownWarp) {
  const cv::Mat ref = Texture({900, 700}, 7);
  // mosaic = reference seen through the inverse warp: ref = H * mosaic.
  const Eigen::Matrix3d h = KnownWarp();
  cv::Mat hcv(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) hcv.at<double>(i, k) = h(i, k);
  cv::Mat mosaic;
  cv::warpPerspective(ref, mosaic, hcv, {900, 700}, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP);
  RegistrationOptions o;
  o.method = RegistrationMethod::kAuto;
  o.auto_options.coarse_max_px = 400;  // exercise the full-resolution refinement
  const Registration reg = Register(o, MakeEvalRaster(mosaic), MakeEvalRaster(ref));
  ASSERT_TRUE(reg.ok) << reg.failure_reason;
  EXPECT_GE(reg.inliers, 50);
  double worst = 0;
  for (const Eigen::Vector2d& p :
       {Eigen::Vector2d(100, 100), Eigen::Vector2d(800, 120), Eigen::Vector2d(450, 350),
        Eigen::Vector2d(150, 600), Eigen::Vector2d(750, 600)})
    worst = std::max(
        worst, (ApplyHomography(reg.reference_from_mosaic, p) - ApplyHomography(h, p)).norm());
  EXPECT_LT(worst, 0.5);
}

TEST(RegistrationTest, AutoOnUnrelatedImagesFailsAsAResult) {
  const cv::Mat a = Texture({400, 300}, 1);
  const cv::Mat b = cv::Mat(300, 400, CV_8U, cv::Scalar(90));  // no features
  RegistrationOptions o;
  o.method = RegistrationMethod::kAuto;
  const Registration reg = Register(o, MakeEvalRaster(a), MakeEvalRaster(b));
  EXPECT_FALSE(reg.ok);
  EXPECT_NE(reg.failure_reason.find("matches"), std::string::npos) << reg.failure_reason;
}

TEST(RegistrationTest, GeoNeedsGeoreferencing) {
  RegistrationOptions o;
  o.method = RegistrationMethod::kGeo;
  const cv::Mat a = Texture({64, 64}, 1);
  EXPECT_THROW(Register(o, MakeEvalRaster(a), MakeEvalRaster(a)), Error);
}

TEST(RegistrationTest, GeoMapsThroughGeotransforms) {
  // Reference 2 cm/px; mosaic 1 cm/px, origin 10 cm east and 4 cm south.
  EvalRaster ref = MakeEvalRaster(Texture({100, 80}, 2));
  EvalRaster mos = MakeEvalRaster(Texture({200, 160}, 3));
  ref.georeferenced = mos.georeferenced = true;
  ref.crs_wkt = mos.crs_wkt = "EPSG:32633";
  ref.geotransform = {500000.0, 0.02, 0, 4000000.0, 0, -0.02};
  mos.geotransform = {500000.1, 0.01, 0, 3999999.96, 0, -0.01};
  RegistrationOptions o;
  o.method = RegistrationMethod::kGeo;
  const Registration reg = Register(o, mos, ref);
  ASSERT_TRUE(reg.ok);
  // Reference pixel centre (x, y) is at east 500000 + 0.02 (x + 0.5): in the
  // mosaic that is corner column (0.02 (x + 0.5) - 0.1) / 0.01.
  for (const auto& p : {cv::Point(0, 0), cv::Point(37, 11), cv::Point(99, 79)}) {
    const double ex = (0.02 * (p.x + 0.5) - 0.1) / 0.01 - 0.5;
    const double ey = (0.02 * (p.y + 0.5) - 0.04) / 0.01 - 0.5;
    EXPECT_NEAR(reg.mosaic_x.at<float>(p), ex, 1e-3);
    EXPECT_NEAR(reg.mosaic_y.at<float>(p), ey, 1e-3);
  }
}

}  // namespace
}  // namespace evortho
