// The part alignment of a split-merge survey (pipeline/survey_align.h) against
// known part offsets: the solver alone on shared camera centres, then a
// synthetic 2-part plan (mosaics rendered from one ground texture, part 1
// displaced by a known similarity) aligned and merged tile by tile.
#include "pipeline/survey_align.h"

#include <cmath>
#include <filesystem>
#include <random>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "io/csv.h"
#include "io/geotiff.h"
#include "io/image_io.h"
#include "pipeline/survey_merge.h"
#include "pipeline/survey_plan.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

PartTransform MakeTransform(Eigen::Vector2d ref, double scale, double yaw_deg, Eigen::Vector2d t) {
  PartTransform s;
  s.ref_m = ref;
  s.a = scale * std::cos(yaw_deg * M_PI / 180);
  s.b = scale * std::sin(yaw_deg * M_PI / 180);
  s.t_m = t;
  return s;
}

// Three parts along east over a 10 m grid of true camera centres; part k
// sees its images through truth[k]^-1 (plus 5 mm noise), GNSS is the truth
// plus 2 cm noise.
struct SolverCase {
  std::vector<PartTransform> truth;
  PartCentres centres;
  std::map<std::string, Eigen::Vector2d> gnss;
  std::vector<Eigen::Vector2d> position;  // per image, true
};

SolverCase MakeSolverCase() {
  SolverCase c;
  const Eigen::Vector2d o(500000, 4000000);
  c.truth = {MakeTransform(o + Eigen::Vector2d(50, 50), 1.0, 0.0, {0.3, -0.2}),
             MakeTransform(o + Eigen::Vector2d(150, 50), 1.003, 0.25, {-0.4, 0.5}),
             MakeTransform(o + Eigen::Vector2d(250, 50), 0.998, -0.15, {0.2, 0.35})};
  c.centres.resize(3);
  std::mt19937 rng(7);
  std::normal_distribution<double> mm5(0, 0.005), cm2(0, 0.02);
  int id = 0;
  for (double e = 0; e <= 300; e += 10)
    for (double n = 0; n <= 100; n += 10, ++id) {
      const std::string name = "img" + std::to_string(id) + ".png";
      const Eigen::Vector2d x = o + Eigen::Vector2d(e, n);
      c.gnss[name] = x + Eigen::Vector2d(cm2(rng), cm2(rng));
      for (int k = 0; k < 3; ++k)  // cores of 100 m, 20 m of overlap each side
        if (e >= 100 * k - 20 && e <= 100 * (k + 1) + 20)
          c.centres[k][name] = c.truth[k].Inverse(x) + Eigen::Vector2d(mm5(rng), mm5(rng));
    }
  return c;
}

// Largest distance between two transforms over a part's 140 x 100 m.
double TransformError(const PartTransform& a, const PartTransform& b) {
  double worst = 0;
  for (double e : {-70.0, 70.0})
    for (double n : {-50.0, 50.0}) {
      const Eigen::Vector2d x = a.ref_m + Eigen::Vector2d(e, n);
      worst = std::max(worst, (a.Apply(x) - b.Apply(x)).norm());
    }
  return worst;
}

TEST(SurveyAlign, SimilarityRecoversKnownPartOffsets) {
  const SolverCase c = MakeSolverCase();
  const PartAlignment a = SolvePartAlignment(PartAlignOptions(), c.centres, c.gnss);
  ASSERT_EQ(a.transforms.size(), 3u);
  EXPECT_EQ(a.shared_pairs, 2 * 5 * 11);  // 5 shared columns of 11 images at each cut
  for (int k = 0; k < 3; ++k)
    EXPECT_LT(TransformError(a.transforms[k], c.truth[k]), 0.03) << "part " << k;
  // Before: the parts disagree by decimetres; after: at the noise.
  EXPECT_GT(a.before_median_m, 0.3);
  EXPECT_LT(a.after_median_m, 0.015);
  EXPECT_LT(a.after_max_m, 0.04);
}

TEST(SurveyAlign, GaugeIsTheGnssMeanOrTheFixedPart) {
  const SolverCase c = MakeSolverCase();
  PartAlignOptions o;
  o.fixed_part = 1;
  o.gnss_weight = 0;
  const PartAlignment a = SolvePartAlignment(o, c.centres, {});
  // Part 1 stays; the others land in part 1's frame: truth[1]^-1 truth[k].
  EXPECT_EQ(a.transforms[1].t_m, Eigen::Vector2d::Zero());
  EXPECT_EQ(a.transforms[1].a, 1.0);
  for (int k : {0, 2}) {
    const Eigen::Vector2d x = c.truth[k].ref_m + Eigen::Vector2d(30, 20);
    const Eigen::Vector2d in_part = c.truth[k].Inverse(x);
    EXPECT_LT((a.transforms[k].Apply(in_part) - c.truth[1].Inverse(x)).norm(), 0.03) << k;
  }
  EXPECT_LT(a.after_median_m, 0.015);
  PartAlignOptions bad;
  bad.fixed_part = 3;
  EXPECT_THROW(SolvePartAlignment(bad, c.centres, c.gnss), Error);
}

TEST(SurveyAlign, TranslationModelAndNoneAndOneBadSharedImage) {
  SolverCase c = MakeSolverCase();
  for (auto& t : c.truth) t.a = 1, t.b = 0;  // translations only
  for (int k = 0; k < 3; ++k)
    for (auto& [name, x] : c.centres[k]) x = c.truth[k].Inverse(c.gnss.at(name));
  // One shared image posed 3 m off in part 1.
  const std::string bad = c.centres[0].rbegin()->first;
  ASSERT_TRUE(c.centres[1].count(bad));
  c.centres[1][bad] += Eigen::Vector2d(3, 0);
  PartAlignOptions o;
  o.model = PartAlignModel::kTranslation;
  const PartAlignment a = SolvePartAlignment(o, c.centres, c.gnss);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(a.transforms[k].a, 1.0);
    EXPECT_EQ(a.transforms[k].b, 0.0);
    EXPECT_LT((a.transforms[k].t_m - c.truth[k].t_m).norm(), 0.01) << "part " << k;
  }
  // Without the robust weights the bad image pulls part 1 by centimetres.
  o.huber_m = 0;
  const PartAlignment plain = SolvePartAlignment(o, c.centres, c.gnss);
  EXPECT_GT((plain.transforms[1].t_m - c.truth[1].t_m).norm(),
            3 * (a.transforms[1].t_m - c.truth[1].t_m).norm());
  o.model = PartAlignModel::kNone;
  const PartAlignment none = SolvePartAlignment(o, c.centres, c.gnss);
  for (const PartTransform& t : none.transforms) EXPECT_EQ(t.t_m, Eigen::Vector2d::Zero());
  EXPECT_EQ(none.after_median_m, none.before_median_m);
}

// ---- A synthetic plan: two parts rendered from one texture.

constexpr double kRes = 0.1;  // m
constexpr int kTile = 64, kWidth = 256, kHeight = 128;
const double kX0 = 500000, kY0 = 4000000;

// Smooth ground texture: blurred noise, sampled bilinearly at UTM points.
struct Ground {
  cv::Mat tex;  // CV_32F, 0.05 m cells, covers the grid with 5 m margin
  Ground() {
    tex.create(static_cast<int>((kHeight * kRes + 10) / 0.05),
               static_cast<int>((kWidth * kRes + 10) / 0.05), CV_32F);
    cv::RNG rng(3);
    rng.fill(tex, cv::RNG::UNIFORM, 0, 255);
    cv::GaussianBlur(tex, tex, cv::Size(0, 0), 3);
    cv::normalize(tex, tex, 20, 235, cv::NORM_MINMAX);
  }
  float At(const Eigen::Vector2d& x) const {
    const float c = static_cast<float>((x.x() - (kX0 - 5)) / 0.05 - 0.5);
    const float r = static_cast<float>(((kY0 + 5) - x.y()) / 0.05 - 0.5);
    cv::Mat out;
    cv::getRectSubPix(tex, cv::Size(1, 1), cv::Point2f(c, r), out);
    return out.at<float>(0, 0);
  }
};

Eigen::Vector2d Utm(double col, double row) {
  return {kX0 + (col + 0.5) * kRes, kY0 - (row + 0.5) * kRes};
}

// Part k over plan columns [col0, col0 + width): pixel X_part shows the
// ground at truth(X_part); cameras every 2 m in the part's frame.
void WritePart(const std::string& plan_dir, int k, int col0, int width, const PartTransform& truth,
               const Ground& ground) {
  const std::string dir = PlanPartDir(plan_dir, k);
  fs::create_directories(dir);
  cv::Mat img(kHeight, width, CV_8UC4, cv::Scalar::all(0));
  for (int r = 0; r < kHeight; ++r)
    for (int c = 0; c < width; ++c) {
      const uchar v = cv::saturate_cast<uchar>(ground.At(truth.Apply(Utm(col0 + c, r))));
      img.at<cv::Vec4b>(r, c) = {v, v, v, 255};
    }
  const GeoTransform gt = {kX0 + col0 * kRes, kRes, 0, kY0, 0, -kRes};
  GeoTiffWriterOptions go;
  go.tile_size = kTile;
  go.alpha = true;
  WriteGeoTiff(dir + "/mosaic.tif", img, gt, CrsFromEpsg(32633), go);
  std::vector<std::vector<std::string>> rows;
  // A 2 m lattice of true positions; the name says where, so the images of
  // the overlap are shared.
  for (int e = 1; e < kWidth * kRes; e += 2)
    for (int n = 1; n < kHeight * kRes; n += 2) {
      if (e < col0 * kRes || e >= (col0 + width) * kRes) continue;
      const Eigen::Vector2d x(kX0 + e, kY0 - n);
      const Eigen::Vector2d c = truth.Inverse(x);
      rows.push_back({"i" + std::to_string(e) + "_" + std::to_string(n), std::to_string(c.x()),
                      std::to_string(c.y()), "40", "1", "0", "0", "0", "sfm"});
    }
  WriteCsvAtomic(dir + "/poses.csv",
                 {"file", "easting", "northing", "up", "qw", "qx", "qy", "qz", "source"}, rows);
  const nlohmann::json j = {{"part", k},
                            {"num_images", rows.size()},
                            {"images_registered", rows.size()},
                            {"mode_used", "sfm"},
                            {"width_px", width},
                            {"height_px", kHeight},
                            {"tile_x0", col0 / kTile},
                            {"tile_y0", 0},
                            {"seconds", 1.0},
                            {"peak_rss_bytes", 1}};
  WriteTextFileAtomic(dir + "/part.json", j.dump());
}

struct SyntheticPlan {
  testing::TempDir dir{"evortho_align"};
  std::string plan_dir = dir.Join("plan");
  Ground ground;
  PartTransform truth1;
  explicit SyntheticPlan(int part1_col0 = 64) {
    SurveyPlan plan;
    plan.frames_dir = dir.Join("frames");  // never read: the GNSS gauge is off
    plan.grid = {32633, kX0, kY0, kRes, kWidth, kHeight, kTile};
    plan.footprint_m = 6.4;
    plan.overlap_m = 6.4;
    plan.num_images = 2;
    const double cut = kX0 + 128 * kRes;
    PlanPart p0, p1;
    p0.index = 0;
    p0.core_m[2] = cut;
    p1.index = 1;
    p1.core_m[0] = cut;
    plan.parts = {p0, p1};
    fs::create_directories(plan_dir);
    WriteSurveyPlan(plan, plan_dir);
    // Part 1 is 0.23 m east, 0.17 m south of the truth and turned 0.1 deg:
    // 2-3 px of the grid, far more than the texture's detail.
    truth1 = MakeTransform(Utm(192, 64), 1.0, 0.1, {0.23, -0.17});
    WritePart(plan_dir, 0, 0, 192, PartTransform(), ground);
    WritePart(plan_dir, 1, part1_col0, kWidth - part1_col0, truth1, ground);
  }
};

// Gray PSNR of the merged tiles against the ground, columns [c0, c1).
double MergedPsnr(const SyntheticPlan& s, int c0, int c1) {
  const std::string out = s.dir.Join("merged.tif");
  FinishSurvey(FinishOptions(), s.plan_dir, out);
  const cv::Mat m = GeoRaster::Open(out).ReadAll();
  double sse = 0;
  int n = 0;
  for (int r = 8; r < kHeight - 8; ++r)
    for (int c = c0; c < c1; ++c) {
      const cv::Vec4b v = m.at<cv::Vec4b>(r, c);
      if (v[3] == 0) continue;
      const double d = v[0] - s.ground.At(Utm(c, r));
      sse += d * d;
      ++n;
    }
  return 10 * std::log10(255.0 * 255 / std::max(1e-9, sse / std::max(1, n)));
}

void MergeAll(const std::string& plan_dir) {
  for (int t = 0; t < (kWidth / kTile) * (kHeight / kTile); ++t)
    MergeTile(MergeTileOptions(), plan_dir, t);
}

TEST(SurveyAlign, MergedPartsLandOnTheGroundOnlyWhenAligned) {
  SyntheticPlan s;
  PartAlignOptions o;
  o.gnss_weight = 0;
  o.fixed_part = 0;
  const PartAlignment a = AlignParts(o, s.plan_dir);
  EXPECT_LT(TransformError(a.transforms[1], s.truth1), 0.005);
  EXPECT_GT(a.before_median_m, 0.2);
  EXPECT_LT(a.after_median_m, 0.002);
  BalanceParts(PartGainsOptions(), s.plan_dir);
  MergeAll(s.plan_dir);
  // Part 1's core (columns 128..255, away from the alpha edge) and the band
  // of the cross-fade (columns 112..144).
  const double core_aligned = MergedPsnr(s, 150, 248), band_aligned = MergedPsnr(s, 112, 144);
  const FinishSummary f = FinishSurvey(FinishOptions(), s.plan_dir, s.dir.Join("f.tif"));
  EXPECT_EQ(f.align_model, "similarity");
  EXPECT_GT(f.shared_median_h_m, 0.2);
  EXPECT_LT(f.aligned_median_h_m, 0.002);

  o.model = PartAlignModel::kNone;
  AlignParts(o, s.plan_dir);
  BalanceParts(PartGainsOptions(), s.plan_dir);
  MergeAll(s.plan_dir);
  const double core_none = MergedPsnr(s, 150, 248), band_none = MergedPsnr(s, 112, 144);
  std::printf("PSNR vs ground: part 1 core %.2f dB aligned / %.2f dB not; band %.2f / %.2f dB\n",
              core_aligned, core_none, band_aligned, band_none);
  EXPECT_GT(core_aligned, 35.0);  // bilinear resampling of a smooth texture
  EXPECT_GT(core_aligned, core_none + 10);
  EXPECT_GT(band_aligned, band_none + 5);
}

TEST(SurveyAlign, MergeTileOpensOnlyThePartsCoveringTheTile) {
  SyntheticPlan s(128);  // part 1 over tiles 2-3 only
  PartAlignOptions o;
  o.gnss_weight = 0;
  o.fixed_part = 0;
  AlignParts(o, s.plan_dir);
  BalanceParts(PartGainsOptions(), s.plan_dir);
  // Part 1's mosaic unreadable: tile 0 (part 0 alone, feather margin
  // included) still merges, tile 3 (needs part 1) names the file.
  WriteTextFileAtomic(PlanPartDir(s.plan_dir, 1) + "/mosaic.tif", "not a tiff");
  const MergeTileSummary t0 = MergeTile(MergeTileOptions(), s.plan_dir, 0);
  EXPECT_EQ(t0.num_parts, 1);
  EXPECT_EQ(t0.covered_pixels, kTile * kTile);
  try {
    MergeTile(MergeTileOptions(), s.plan_dir, 3);
    ADD_FAILURE() << "tile 3 merged without part 1's mosaic";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("parts/1/mosaic.tif"), std::string::npos) << e.what();
  }
}

// finish: a VRT of the tiles (output .vrt, or a grid above the limit) with
// the same pixels as the GeoTIFF.
TEST(SurveyAlign, FinishWritesAVrtOfTheTilesAboveTheLimit) {
  SyntheticPlan s;
  PartAlignOptions o;
  o.gnss_weight = 0;
  o.fixed_part = 0;
  AlignParts(o, s.plan_dir);
  MergeAll(s.plan_dir);
  const FinishSummary tif = FinishSurvey(FinishOptions(), s.plan_dir, s.dir.Join("m.tif"));
  EXPECT_FALSE(tif.vrt);
  FinishOptions fo;
  fo.vrt_above_px = kWidth * kHeight - 1;
  const FinishSummary vrt = FinishSurvey(fo, s.plan_dir, s.dir.Join("big.tif"));
  EXPECT_TRUE(vrt.vrt);
  EXPECT_EQ(vrt.output_path, s.dir.Join("big.vrt"));
  EXPECT_FALSE(fs::exists(s.dir.Join("big.tif")));
  EXPECT_EQ(vrt.tiles_written, 8);
  const FinishSummary named = FinishSurvey(FinishOptions(), s.plan_dir, s.dir.Join("n.vrt"));
  EXPECT_TRUE(named.vrt);
  for (const std::string& path : {vrt.output_path, named.output_path}) {
    const GeoRaster a = GeoRaster::Open(path), b = GeoRaster::Open(tif.output_path);
    EXPECT_EQ(a.info().width, kWidth);
    EXPECT_EQ(a.info().height, kHeight);
    EXPECT_EQ(a.info().epsg, 32633);
    for (int i = 0; i < 6; ++i)
      EXPECT_DOUBLE_EQ(a.info().geotransform[i], b.info().geotransform[i]);
    EXPECT_EQ(cv::norm(a.ReadAll(), b.ReadAll(), cv::NORM_INF), 0) << path;
  }
  fo.vrt_above_px = kWidth * kHeight;  // not above
  EXPECT_FALSE(FinishSurvey(fo, s.plan_dir, s.dir.Join("m2.tif")).vrt);
}

}  // namespace
}  // namespace evortho
