// Seamline refinement: the swap-move graph cut on small label problems with
// a known best seam, and whole mosaics of a scene whose score seam runs over
// a high-contrast roof (the refined seam must go around it).
#include "ortho/seams.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <utility>

#include "core/attitude.h"
#include "core/error.h"
#include "io/geotiff.h"
#include "ortho/orthomosaic.h"
#include "tests/ortho/synthetic_scene.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// ---------------------------------------------------------------- core

// Ground of the label problems: flat 100 except a checkerboard (50/220)
// in columns [26, 34].
float Ground(int r, int c) {
  if (c >= 26 && c <= 34) return ((r + c) % 2) ? 220.f : 50.f;
  return 100.f;
}

// Two layers on a 40x60 grid: layer 0 sees columns [0, 40), layer 1
// columns [20, 60) and is misregistered by one column (shift).
std::vector<SeamLayer> TwoLayers(const cv::Mat& labels, int radius, int shift) {
  std::vector<SeamLayer> layers(2);
  for (int k = 0; k < 2; ++k) {
    SeamLayer& l = layers[k];
    l.roi = k == 0 ? cv::Rect(0, 0, 40, 40) : cv::Rect(20, 0, 40, 40);
    l.colour.create(l.roi.size(), CV_32FC3);
    for (int r = 0; r < l.roi.height; ++r)
      for (int c = 0; c < l.roi.width; ++c) {
        const float v = Ground(r, l.roi.x + c + (k == 1 ? shift : 0));
        l.colour.at<cv::Vec3f>(r, c) = cv::Vec3f(v, v, v);
      }
    l.valid = cv::Mat(l.roi.size(), CV_8U, cv::Scalar(255));
    l.allowed = CorridorMask(labels, k, l.roi, l.valid, radius);
  }
  return layers;
}

cv::Mat ScoreLabels() {
  // Score seam between columns 29 and 30: through the checkerboard.
  cv::Mat labels(40, 60, CV_32S, cv::Scalar(0));
  labels.colRange(30, 60).setTo(1);
  return labels;
}

TEST(Seams, CutLeavesTheHighContrastBand) {
  cv::Mat labels = ScoreLabels();
  const auto layers = TwoLayers(labels, 8, 1);
  SeamOptions o;
  const SeamSummary s = RefineSeamLabels(o, layers, &labels);
  std::printf("seam cost %.0f -> %.0f, %lld cells moved, %d moves\n", s.energy_before,
              s.energy_after, static_cast<long long>(s.num_cells_changed), s.num_moves);
  EXPECT_GT(s.num_cells_changed, 0);
  EXPECT_LT(s.energy_after, 0.1 * s.energy_before);
  // Every row still has one seam, now outside the checkerboard, and every
  // cell keeps an allowed layer.
  for (int r = 0; r < labels.rows; ++r) {
    int seams = 0;
    for (int c = 0; c + 1 < labels.cols; ++c) {
      if (labels.at<int>(r, c) != labels.at<int>(r, c + 1)) {
        ++seams;
        EXPECT_TRUE(c + 1 < 26 || c > 34) << "row " << r << " seam at " << c;
      }
    }
    EXPECT_EQ(seams, 1) << "row " << r;
    for (int c = 0; c < labels.cols; ++c) {
      const int k = labels.at<int>(r, c);
      ASSERT_TRUE(k == 0 || k == 1);
      const SeamLayer& l = layers[k];
      ASSERT_TRUE(l.roi.contains(cv::Point(c, r)));
      EXPECT_TRUE(l.allowed.at<uchar>(r - l.roi.y, c - l.roi.x));
    }
  }
  // Energy reported = energy of the returned labels.
  EXPECT_NEAR(SeamEnergy(o, layers, labels), s.energy_after, 1e-6 * s.energy_before);
}

TEST(Seams, CorridorBoundsTheMove) {
  // With a 2-cell corridor the seam cannot leave the band; it may only move
  // by 2 columns around the score seam, and the cost must not increase.
  cv::Mat labels = ScoreLabels();
  const cv::Mat initial = labels.clone();
  const auto layers = TwoLayers(labels, 2, 1);
  const SeamSummary s = RefineSeamLabels(SeamOptions(), layers, &labels);
  EXPECT_LE(s.energy_after, s.energy_before);
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c)
      if (labels.at<int>(r, c) != initial.at<int>(r, c)) {
        EXPECT_GE(c, 28);
        EXPECT_LE(c, 31);
      }
}

TEST(Seams, ScoreModeAndZeroCorridorKeepLabels) {
  cv::Mat labels = ScoreLabels();
  const cv::Mat initial = labels.clone();
  SeamOptions o;
  o.mode = SeamMode::kScore;
  auto layers = TwoLayers(labels, 8, 1);
  EXPECT_EQ(RefineSeamLabels(o, layers, &labels).num_cells_changed, 0);
  EXPECT_EQ(cv::countNonZero(labels != initial), 0);
  o.mode = SeamMode::kGraphCut;
  layers = TwoLayers(labels, 0, 1);
  EXPECT_EQ(RefineSeamLabels(o, layers, &labels).num_cells_changed, 0);
  EXPECT_EQ(cv::countNonZero(labels != initial), 0);
}

TEST(Seams, OptionsAndNames) {
  SeamOptions o;
  std::string why;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.corridor_m = -1;
  EXPECT_FALSE(o.Check(&why));
  o = SeamOptions();
  o.max_cells = 100;
  EXPECT_FALSE(o.Check(&why));
  o = SeamOptions();
  o.contrast_weight = std::nan("");
  EXPECT_FALSE(o.Check(&why));
  EXPECT_EQ(SeamModeFromName("graphcut"), SeamMode::kGraphCut);
  EXPECT_EQ(SeamModeFromName("score"), SeamMode::kScore);
  EXPECT_EQ(SeamModeName(SeamMode::kGraphCut), "graphcut");
  EXPECT_THROW(SeamModeFromName("voronoi"), Error);
  OrthoOptions oo;
  oo.seams.max_sweeps = 0;
  EXPECT_FALSE(oo.Check(&why));
}

// ---------------------------------------------------------------- mosaics

// ENU ground: gentle shading, and a 8 m x 12 m roof with a 0.8 m
// checkerboard centred on x = 0 (where the score seam of the two frames is).
double RoofWorld(double x, double y, int ch) {
  if (std::abs(x) < 4 && std::abs(y) < 6) {
    const int q = static_cast<int>(std::floor(x / 0.8) + std::floor(y / 0.8));
    return (q % 2 == 0 ? 40 : 230) - 5 * ch;
  }
  return 120 + 8 * std::sin(2 * M_PI * x / 11) * std::cos(2 * M_PI * y / 13) + 10 * ch;
}

// Two nadir frames 18 m apart at 30 m; the second is rendered from a camera
// 0.4 m east of its pose (a pose error: ~2 px of misregistration at 0.2 m).
Scene RoofScene(double spacing_m = 18) {
  return testing::TwoNadirFrames(
      "roof", spacing_m, [](double x, double y, int ch, int) { return RoofWorld(x, y, ch); },
      [](int k) { return Eigen::Vector3d(k == 1 ? 0.4 : 0, 0, 0); });
}

OrthoOptions RoofOptions(SeamMode mode) {
  OrthoOptions o;
  o.resolution_m = 0.2;
  o.tile_size = 128;
  o.num_threads = 2;
  o.exposure.enabled = false;
  o.blend.mode = BlendMode::kNone;  // the raw seam
  o.seams.mode = mode;
  o.seams.cell_px = 2;  // 0.4 m coarse cells
  o.seams.corridor_m = 6;
  // The second frame's 2 px misregistration on the checkerboard roof is a
  // disagreement the mover pass (ortho/movers.h) would take for a mover and
  // cut into; this test measures the seams alone (docs/ortho.md, limits).
  o.movers.enabled = false;
  return o;
}

struct SeamStats {
  double truth_contrast = 0;  // mean |T(p) - T(q)| across seam edges
  double mosaic_step = 0;     // mean |M(p) - M(q)| across seam edges
  int64_t edges = 0;
  int64_t unseen = 0;  // labelled pixels their frame does not see
};

SeamStats MeasureRoofSeams(const Scene& scene, const std::string& mosaic,
                           const std::string& labels_path) {
  GeoRaster mr = GeoRaster::Open(mosaic);
  const cv::Mat m = mr.ReadAll();
  const cv::Mat l = GeoRaster::Open(labels_path).ReadAll();
  const RasterInfo& info = mr.info();
  auto enu = [&](int x, int y) {
    const Eigen::Vector2d en = info.GeoFromPixel(x + 0.5, y + 0.5);
    return scene.site.EnuFromUtm(Eigen::Vector3d(en.x(), en.y(), scene.site.origin().alt_m));
  };
  SeamStats s;
  double sum_t = 0, sum_m = 0;
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const int a = l.at<uint16_t>(y, x);
      if (a == 0) continue;
      // Valid label: the frame sees the ground point of the pixel.
      const Image& im = scene.images[a - 1];
      const Camera& cam = scene.cameras.at(im.camera_id);
      Eigen::Vector3d p = enu(x, y);
      p.z() = 0;  // the ground plane
      const Eigen::Vector2d uv = cam.ImgFromCam(im.cam_from_world * p);
      if (!(uv.x() >= 0 && uv.y() >= 0 && uv.x() <= cam.width - 1 && uv.y() <= cam.height - 1))
        ++s.unseen;
      for (auto [dx, dy] : {std::pair{1, 0}, std::pair{0, 1}}) {
        if (x + dx >= m.cols || y + dy >= m.rows) continue;
        const int b = l.at<uint16_t>(y + dy, x + dx);
        if (b == 0 || b == a) continue;
        const Eigen::Vector3d q = enu(x + dx, y + dy);
        for (int c = 0; c < 3; ++c) {
          sum_t += std::abs(RoofWorld(p.x(), p.y(), c) - RoofWorld(q.x(), q.y(), c));
          sum_m += std::abs(m.ptr<uchar>(y)[x * 4 + c] - m.ptr<uchar>(y + dy)[(x + dx) * 4 + c]);
        }
        ++s.edges;
      }
    }
  if (s.edges) {
    s.truth_contrast = sum_t / (3.0 * s.edges);
    s.mosaic_step = sum_m / (3.0 * s.edges);
  }
  return s;
}

TEST(Seams, RefinedSeamGoesAroundTheRoof) {
  testing::TempDir dir;
  const Scene scene = RoofScene();
  OrthoOptions score = RoofOptions(SeamMode::kScore);
  score.labels_path = dir.Join("la.tif");
  const OrthoSummary ss = BuildOrthomosaic(score, scene, dir.Join("a.tif"));
  OrthoOptions cut = RoofOptions(SeamMode::kGraphCut);
  cut.labels_path = dir.Join("lb.tif");
  const OrthoSummary sc = BuildOrthomosaic(cut, scene, dir.Join("b.tif"));
  EXPECT_EQ(ss.seams.mode, "score");
  EXPECT_EQ(sc.seams.mode, "graphcut");
  EXPECT_EQ(sc.seams.cell_px, 2);
  EXPECT_GT(sc.seams.num_cells_changed, 50);
  EXPECT_EQ(ss.covered_pixels, sc.covered_pixels);
  const SeamStats a = MeasureRoofSeams(scene, dir.Join("a.tif"), dir.Join("la.tif"));
  const SeamStats b = MeasureRoofSeams(scene, dir.Join("b.tif"), dir.Join("lb.tif"));
  std::printf(
      "roof seam: score: contrast %.2f, step %.2f over %lld edges; graphcut: "
      "contrast %.2f, step %.2f over %lld edges\n",
      a.truth_contrast, a.mosaic_step, static_cast<long long>(a.edges), b.truth_contrast,
      b.mosaic_step, static_cast<long long>(b.edges));
  ASSERT_GT(a.edges, 100);
  ASSERT_GT(b.edges, 100);
  EXPECT_GT(a.truth_contrast, 10);  // the score seam does cross the roof
  EXPECT_LT(b.truth_contrast, 0.25 * a.truth_contrast);
  EXPECT_LT(b.mosaic_step, 0.25 * a.mosaic_step);
  EXPECT_EQ(a.unseen, 0);
  EXPECT_EQ(b.unseen, 0);
}

// testing::MeanSeamStep of an RGB mosaic, which must have seams to measure.
double MeanSeamStep(const std::string& mosaic, const std::string& labels) {
  int64_t pairs = 0;
  const double step = testing::MeanSeamStep(mosaic, labels, &pairs);
  EXPECT_GT(3 * pairs, 100);
  return step;
}

TEST(Seams, SeamStepWithAndWithoutRefinement) {
  // The exposure scene of orthomosaic_test (gains 0.75..1.2): without
  // compensation the refined seams avoid the bright (large step) areas.
  testing::TempDir dir;
  testing::SyntheticSceneOptions so;
  so.gains = {1.0, 0.75, 1.2, 0.85, 1.1, 0.8};
  const Scene scene = testing::MakeSyntheticScene(so);
  double step[2][2];  // [score, graphcut][raw, gains + multiband]
  for (int mode = 0; mode < 2; ++mode)
    for (int fixed = 0; fixed < 2; ++fixed) {
      OrthoOptions o;
      o.resolution_m = 0.2;
      o.tile_size = 128;
      o.num_threads = 2;
      o.seams.mode = mode ? SeamMode::kGraphCut : SeamMode::kScore;
      o.exposure.enabled = fixed;
      o.blend.mode = fixed ? BlendMode::kMultiband : BlendMode::kNone;
      const std::string name = std::to_string(mode) + std::to_string(fixed);
      o.labels_path = dir.Join("l" + name + ".tif");
      BuildOrthomosaic(o, scene, dir.Join("m" + name + ".tif"));
      step[mode][fixed] = MeanSeamStep(dir.Join("m" + name + ".tif"), o.labels_path);
    }
  std::printf(
      "seam step: score seams: raw %.2f, gains+multiband %.2f; "
      "graphcut seams: raw "
      "%.2f, gains+multiband %.2f\n",
      step[0][0], step[0][1], step[1][0], step[1][1]);
  EXPECT_LT(step[1][0], step[0][0]);
  EXPECT_LT(step[1][1], step[1][0] / 3);
  EXPECT_LT(step[0][1], step[0][0] / 3);
}

TEST(Seams, TileSizeDoesNotChangeTheRefinedMosaic) {
  testing::TempDir dir;
  testing::SyntheticSceneOptions so;
  so.gains = {1.0, 0.8, 1.15, 0.9, 1.05, 0.85};
  const Scene scene = testing::MakeSyntheticScene(so);
  OrthoOptions a;
  a.resolution_m = 0.2;
  a.num_threads = 2;
  a.seams.mode = SeamMode::kGraphCut;
  a.seams.cell_px = 3;  // not a divisor of the tile sizes
  a.tile_size = 64;
  OrthoOptions b = a;
  b.tile_size = 256;
  a.labels_path = dir.Join("la.tif");
  b.labels_path = dir.Join("lb.tif");
  const OrthoSummary sa = BuildOrthomosaic(a, scene, dir.Join("a.tif"));
  BuildOrthomosaic(b, scene, dir.Join("b.tif"));
  EXPECT_GT(sa.seams.num_cells_changed, 0);
  const cv::Mat ma = GeoRaster::Open(dir.Join("a.tif")).ReadAll();
  const cv::Mat mb = GeoRaster::Open(dir.Join("b.tif")).ReadAll();
  ASSERT_EQ(ma.size(), mb.size());
  EXPECT_LE(cv::norm(ma, mb, cv::NORM_INF), 1.0);
  const cv::Mat la = GeoRaster::Open(dir.Join("la.tif")).ReadAll();
  const cv::Mat lb = GeoRaster::Open(dir.Join("lb.tif")).ReadAll();
  EXPECT_EQ(cv::countNonZero(la != lb), 0);
}

TEST(Seams, NoOverlapIsUnchanged) {
  // Two islands 200 m apart: nothing to cut, same mosaic as score seams.
  testing::TempDir dir;
  const Scene scene = RoofScene(200);
  OrthoOptions cut = RoofOptions(SeamMode::kGraphCut);
  cut.resolution_m = 0.5;
  OrthoOptions score = cut;
  score.seams.mode = SeamMode::kScore;
  const OrthoSummary sc = BuildOrthomosaic(cut, scene, dir.Join("b.tif"));
  const OrthoSummary ss = BuildOrthomosaic(score, scene, dir.Join("a.tif"));
  EXPECT_EQ(sc.seams.num_moves, 0);
  EXPECT_EQ(sc.seams.num_cells_changed, 0);
  EXPECT_EQ(sc.covered_pixels, ss.covered_pixels);
  EXPECT_GT(sc.num_empty_tiles, 0);
  const cv::Mat ma = GeoRaster::Open(dir.Join("a.tif")).ReadAll();
  const cv::Mat mb = GeoRaster::Open(dir.Join("b.tif")).ReadAll();
  EXPECT_EQ(cv::norm(ma, mb, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace evortho
