// Moving objects in the overlaps (ortho/movers.h): a car that moved between
// two views must appear once and whole in the mosaic (or not at all), never
// twice or half-transparent; the seams must not cut through it. Checked
// against the known ground and car positions, with the same scene built
// without mover handling as the case that fails.
#include "ortho/movers.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/attitude.h"
#include "io/geotiff.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// A 4.4 m x 1.8 m car centred on (car_x, 0), or none (car_x = NaN), on a
// gently shaded ground.
double CarWorld(double x, double y, int ch, double car_x) {
  if (std::abs(x - car_x) < 2.2 && std::abs(y) < 0.9) return 225 - 10 * ch;
  return 110 + 10 * std::sin(2 * M_PI * x / 7) * std::cos(2 * M_PI * y / 5) + 10 * ch;
}

constexpr double kCarX[2] = {-0.5, 5.5};  // car centre in frame 0 and frame 1

// Two nadir frames 18 m apart at 30 m (score seam at x = 0); the car
// straddles the seam in frame 0 and has moved 6 m east in frame 1.
Scene MovedCarScene() {
  return testing::TwoNadirFrames(
      "car", 18, [](double x, double y, int ch, int k) { return CarWorld(x, y, ch, kCarX[k]); });
}

struct GhostCount {
  int64_t bad[3] = {0, 0, 0};  // pixels off: car where frame 0 saw it, frame 1, nowhere
  int64_t seam_edges_on_car = 0;  // label changes inside either car's footprint
  int64_t Best() const { return std::min({bad[0], bad[1], bad[2]}); }
};

// Pixels whose colour is off the world with the car in one place (or none)
// by > 40 levels where that world is flat within one pixel (its own edges
// are interpolated).
GhostCount CountGhosts(const Scene& scene, const std::string& mosaic, const std::string& labels) {
  GeoRaster mr = GeoRaster::Open(mosaic);
  const cv::Mat m = mr.ReadAll();
  const cv::Mat l = GeoRaster::Open(labels).ReadAll();
  const RasterInfo& info = mr.info();
  const double res = std::abs(info.geotransform[1]);
  GhostCount g;
  const double hyp[3] = {kCarX[0], kCarX[1], std::nan("")};
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const uchar* px = m.ptr<uchar>(y) + 4 * x;
      if (px[3] == 0) continue;
      const Eigen::Vector2d en = info.GeoFromPixel(x + 0.5, y + 0.5);
      const Eigen::Vector3d p =
          scene.site.EnuFromUtm(Eigen::Vector3d(en.x(), en.y(), scene.site.origin().alt_m));
      for (int h = 0; h < 3; ++h) {
        bool flat = true;
        double worst = 0;
        for (int ch = 0; ch < 3 && flat; ++ch) {
          const double e = CarWorld(p.x(), p.y(), 2 - ch, hyp[h]);  // mosaic is BGR
          for (double dx : {-1.5 * res, 1.5 * res})
            for (double dy : {-1.5 * res, 1.5 * res})
              if (std::abs(CarWorld(p.x() + dx, p.y() + dy, 2 - ch, hyp[h]) - e) > 20)
                flat = false;
          worst = std::max(worst, std::abs(px[ch] - e));
        }
        if (flat && worst > 40) ++g.bad[h];
      }
      for (double cx : kCarX) {
        if (std::abs(p.x() - cx) > 2.2 - res || std::abs(p.y()) > 0.9 - res) continue;
        if (x + 1 < m.cols && l.at<uint16_t>(y, x + 1) != l.at<uint16_t>(y, x)) ++g.seam_edges_on_car;
        if (y + 1 < m.rows && l.at<uint16_t>(y + 1, x) != l.at<uint16_t>(y, x)) ++g.seam_edges_on_car;
      }
    }
  return g;
}

OrthoOptions CarOptions(bool movers, BlendMode blend, SeamMode seams) {
  OrthoOptions o;
  o.seams.mode = seams;
  o.resolution_m = 0.1;
  o.tile_size = 128;
  o.num_threads = 2;
  o.exposure.enabled = false;
  o.blend.mode = blend;
  o.movers.enabled = movers;
  return o;
}

TEST(Movers, MovedCarAppearsOnceAndWholeAndNoSeamCrossesIt) {
  testing::TempDir dir;
  const Scene scene = MovedCarScene();
  for (SeamMode seams : {SeamMode::kScore, SeamMode::kGraphCut})
    for (BlendMode blend : {BlendMode::kMultiband, BlendMode::kNone}) {
      GhostCount g[2];
      const std::string what = SeamModeName(seams) + "/" + BlendModeName(blend);
      for (int movers = 0; movers < 2; ++movers) {
        OrthoOptions o = CarOptions(movers == 1, blend, seams);
        const std::string name = SeamModeName(seams) + BlendModeName(blend) + std::to_string(movers);
        o.labels_path = dir.Join("l" + name + ".tif");
        BuildOrthomosaic(o, scene, dir.Join("m" + name + ".tif"));
        g[movers] = CountGhosts(scene, dir.Join("m" + name + ".tif"), o.labels_path);
        std::printf("%s movers=%d: off the world with the car at frame 0's place %lld px, "
                    "frame 1's %lld px, none %lld px; seam edges on a car %lld\n",
                    what.c_str(), movers, static_cast<long long>(g[movers].bad[0]),
                    static_cast<long long>(g[movers].bad[1]),
                    static_cast<long long>(g[movers].bad[2]),
                    static_cast<long long>(g[movers].seam_edges_on_car));
      }
      // The score seam cuts the car at frame 0's place and keeps frame 1's
      // copy: without mover handling it shows 1.5 times (the test can fail).
      if (seams == SeamMode::kScore) {
        EXPECT_GT(g[0].Best(), 50) << what;
        EXPECT_GT(g[0].seam_edges_on_car, 10) << what;
      }
      EXPECT_EQ(g[1].Best(), 0) << what;
      EXPECT_EQ(g[1].seam_edges_on_car, 0) << what;
    }
}

TEST(Movers, ResolveKeepsOneCopyOfTwoAndOutvotesWithThree) {
  // 1 x 60 px strips: views see everything; ground 100; a car (200) at
  // columns [10, 20) in view 0, [30, 40) in view 1, [50, 55) in view 2.
  auto strip = [](int a, int b) {
    cv::Mat m(8, 60, CV_32FC3, cv::Scalar::all(100));
    m.colRange(a, b).setTo(cv::Scalar::all(200));
    return m;
  };
  const std::vector<cv::Mat> two = {strip(10, 20), strip(30, 40)};
  const std::vector<cv::Mat> seen(3, cv::Mat(8, 60, CV_8U, cv::Scalar(255)));
  MoverOptions o;
  o.enabled = true;
  o.min_width_m = 0;
  o.margin_m = 0.1;
  cv::Mat label(8, 60, CV_32S, cv::Scalar(0));
  label.colRange(25, 60).setTo(1);  // seam between the two copies
  cv::Mat mask = ResolveMovers(o, two, {seen[0], seen[1]}, 1.0, 0.1, 2, &label);
  int cars = 0;
  for (int c = 0; c < 60; ++c) cars += two[label.at<int>(4, c)].at<cv::Vec3f>(4, c)[0] > 150;
  EXPECT_EQ(cars, 10) << "one whole copy of two";
  EXPECT_GT(cv::countNonZero(mask.row(4)), 20);
  const std::vector<cv::Mat> three = {strip(10, 20), strip(30, 40), strip(50, 55)};
  label = cv::Mat(8, 60, CV_32S, cv::Scalar(0));
  label.colRange(25, 45).setTo(1);
  label.colRange(45, 60).setTo(2);
  mask = ResolveMovers(o, three, seen, 1.0, 0.1, 2, &label);
  cars = 0;
  for (int c = 0; c < 60; ++c) cars += three[label.at<int>(4, c)].at<cv::Vec3f>(4, c)[0] > 150;
  EXPECT_EQ(cars, 0) << "three views outvote the car";
  o.enabled = false;
  label.setTo(0);
  EXPECT_EQ(cv::countNonZero(ResolveMovers(o, three, seen, 1.0, 0.1, 2, &label)), 0);
  std::string why;
  o.agree_levels = 100;
  EXPECT_FALSE(o.Check(&why));
}

}  // namespace
}  // namespace evortho
