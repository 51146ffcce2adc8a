#include "io/geotiff.h"

#include <filesystem>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

cv::Mat Pattern(int w, int h, int channels) {
  cv::Mat m(h, w, CV_8UC(channels));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < channels; ++c)
        m.ptr<uchar>(y)[x * channels + c] = static_cast<uchar>((x * 7 + y * 3 + c * 50) % 256);
  return m;
}

const GeoTransform kGt{500000.0, 0.25, 0, 3350000.0, 0, -0.25};

TEST(GeoTiff, StreamedRgbaRoundTripWithMetadata) {
  testing::TempDir dir;
  const std::string path = dir.Join("m.tif");
  GeoTiffWriterOptions opt;
  opt.tile_size = 64;
  opt.overview_factors = {2, 4};
  const cv::Mat img = Pattern(200, 150, 4);  // BGRA
  {
    GeoTiffWriter w(path, 200, 150, 4, CV_8U, kGt, "EPSG:32614", opt);
    // Streamed in tile-sized pieces, out of order.
    for (int ty = 2; ty >= 0; --ty)
      for (int tx = 0; tx < 4; ++tx) {
        const cv::Rect r = cv::Rect(tx * 64, ty * 64, 64, 64) & cv::Rect(0, 0, 200, 150);
        w.Write(r.x, r.y, img(r));
      }
    EXPECT_FALSE(std::filesystem::exists(path));  // temporary until Close
    w.Close();
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  GeoRaster r = GeoRaster::Open(path);
  const RasterInfo& info = r.info();
  EXPECT_EQ(info.width, 200);
  EXPECT_EQ(info.height, 150);
  EXPECT_EQ(info.bands, 4);
  EXPECT_EQ(info.epsg, 32614);
  EXPECT_TRUE(info.has_geotransform);
  for (int i = 0; i < 6; ++i) EXPECT_DOUBLE_EQ(info.geotransform[i], kGt[i]);
  EXPECT_TRUE(info.is_rgb);
  EXPECT_TRUE(info.has_alpha);
  EXPECT_EQ(info.block_width, 64);
  EXPECT_EQ(info.block_height, 64);
  EXPECT_EQ(info.compression, "DEFLATE");
  EXPECT_EQ(info.predictor, "2");
  EXPECT_EQ(info.overview_count, 2);
  const cv::Mat back = r.ReadAll();
  EXPECT_EQ(cv::norm(back, img, cv::NORM_INF), 0);
  // File order is RGBA: band 1 is red = channel 2 of the BGRA input.
  const cv::Mat rgba = r.ReadAll(/*bgr_order=*/false);
  EXPECT_EQ(rgba.at<cv::Vec4b>(10, 20)[0], img.at<cv::Vec4b>(10, 20)[2]);
  const Eigen::Vector2d g = info.GeoFromPixel(4, 8);
  EXPECT_DOUBLE_EQ(g.x(), 500001.0);
  EXPECT_DOUBLE_EQ(g.y(), 3349998.0);
  const Eigen::Vector2d p = info.PixelFromGeo(g.x(), g.y());
  EXPECT_NEAR(p.x(), 4, 1e-9);
  EXPECT_NEAR(p.y(), 8, 1e-9);
}

TEST(GeoTiff, GrayAlphaAndFloat) {
  testing::TempDir dir;
  GeoTiffWriterOptions opt;
  opt.tile_size = 32;
  const cv::Mat ga = Pattern(40, 30, 2);
  WriteGeoTiff(dir.Join("ga.tif"), ga, kGt, "EPSG:32614", opt);
  RasterInfo info = ReadRasterInfo(dir.Join("ga.tif"));
  EXPECT_EQ(info.bands, 2);
  EXPECT_EQ(info.color_interp[0], "Gray");
  EXPECT_TRUE(info.has_alpha);
  EXPECT_FALSE(info.is_rgb);

  cv::Mat f(30, 40, CV_32F);
  cv::randu(f, -10, 10);
  opt.alpha = false;
  opt.nodata = -9999;
  f.at<float>(3, 4) = -9999;
  WriteGeoTiff(dir.Join("f.tif"), f, kGt, "EPSG:32614", opt);
  GeoRaster r = GeoRaster::Open(dir.Join("f.tif"));
  EXPECT_EQ(r.info().cv_depth, CV_32F);
  EXPECT_EQ(r.info().predictor, "3");
  const cv::Mat d = r.ReadBandAsDouble(1, cv::Rect(0, 0, 40, 30));
  EXPECT_TRUE(std::isnan(d.at<double>(3, 4)));
  EXPECT_DOUBLE_EQ(d.at<double>(5, 5), f.at<float>(5, 5));
}

TEST(GeoTiff, CloudOptimized) {
  testing::TempDir dir;
  GeoTiffWriterOptions opt;
  opt.tile_size = 256;
  opt.cog = true;
  WriteGeoTiff(dir.Join("c.tif"), Pattern(1100, 700, 4), kGt, "EPSG:32614", opt);
  const RasterInfo info = ReadRasterInfo(dir.Join("c.tif"));
  EXPECT_EQ(info.layout, "COG");
  EXPECT_EQ(info.block_width, 256);
  EXPECT_GE(info.overview_count, 2);
  EXPECT_TRUE(info.has_alpha);
  EXPECT_EQ(info.epsg, 32614);
  // Only the final file is left.
  int n = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) (void)e, ++n;
  EXPECT_EQ(n, 1);
}

TEST(GeoTiff, UnclosedWriterLeavesNothing) {
  testing::TempDir dir;
  {
    GeoTiffWriter w(dir.Join("x.tif"), 64, 64, 2, CV_8U, kGt, "EPSG:32614", {});
    w.Write(0, 0, Pattern(64, 64, 2));
  }
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

TEST(GeoTiff, BadInputs) {
  testing::TempDir dir;
  EXPECT_THROW(GeoRaster::Open(dir.Join("missing.tif")), Error);
  testing::WriteTextFile(dir.Join("junk.tif"), "not a tiff");
  EXPECT_THROW(GeoRaster::Open(dir.Join("junk.tif")), Error);
  EXPECT_THROW(GeoTiffWriter(dir.Join("y.tif"), 8, 8, 2, CV_8U, kGt, "EPSG:999999", {}), Error);
  GeoTiffWriterOptions bad;
  bad.tile_size = 100;
  std::string why;
  EXPECT_FALSE(bad.Check(&why));
}

TEST(GeoTiff, TransformPointsMatchesKnownUtm) {
  // Austin, TX (30.27 N, 97.74 W) in UTM 14N.
  const auto out = TransformPoints("EPSG:4326", "EPSG:32614", {{-97.74, 30.27, 0}});
  ASSERT_EQ(out.size(), 1u);
  EXPECT_NEAR(out[0].x(), 620999.0, 200.0);
  EXPECT_NEAR(out[0].y(), 3349546.0, 200.0);
  const auto back = TransformPoints("EPSG:32614", "EPSG:4326", out);
  EXPECT_NEAR(back[0].x(), -97.74, 1e-9);
  EXPECT_NEAR(back[0].y(), 30.27, 1e-9);
}

TEST(GeoTiff, WarpFromAnotherCrs) {
  // A height field h = a + b*lon + c*lat stored in EPSG:4326, warped onto a
  // UTM grid: values must match the field at the UTM cells' lon/lat.
  testing::TempDir dir;
  const int w = 200, h = 200;
  const GeoTransform gt_ll{-97.745, 0.01 / w, 0, 30.275, 0, -0.01 / h};
  cv::Mat f(h, w, CV_32F);
  auto field = [](double lon, double lat) {
    return 100 + 2000 * (lon + 97.745) + 5000 * (lat - 30.265);
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      f.at<float>(y, x) = static_cast<float>(
          field(gt_ll[0] + (x + 0.5) * gt_ll[1], gt_ll[3] + (y + 0.5) * gt_ll[5]));
  GeoTiffWriterOptions opt;
  opt.alpha = false;
  opt.tile_size = 64;
  WriteGeoTiff(dir.Join("ll.tif"), f, gt_ll, "EPSG:4326", opt);
  const auto c = TransformPoints("EPSG:4326", "EPSG:32614", {{-97.74, 30.27, 0}})[0];
  const GeoTransform gt_utm{c.x() - 200, 10, 0, c.y() + 200, 0, -10};
  const cv::Mat warped =
      WarpBandToGrid(dir.Join("ll.tif"), 1, gt_utm, "EPSG:32614", cv::Size(40, 40));
  int checked = 0;
  for (int y = 0; y < 40; y += 7)
    for (int x = 0; x < 40; x += 7) {
      const double e = gt_utm[0] + (x + 0.5) * 10, n = gt_utm[3] - (y + 0.5) * 10;
      const auto ll = TransformPoints("EPSG:32614", "EPSG:4326", {{e, n, 0}})[0];
      ASSERT_FALSE(std::isnan(warped.at<double>(y, x)));
      EXPECT_NEAR(warped.at<double>(y, x), field(ll.x(), ll.y()), 0.05);
      ++checked;
    }
  EXPECT_GT(checked, 20);
  // Outside the source: NaN.
  const GeoTransform far{c.x() + 5000, 10, 0, c.y(), 0, -10};
  const cv::Mat none = WarpBandToGrid(dir.Join("ll.tif"), 1, far, "EPSG:32614", cv::Size(8, 8));
  EXPECT_TRUE(std::isnan(none.at<double>(4, 4)));
}

}  // namespace
}  // namespace evortho
