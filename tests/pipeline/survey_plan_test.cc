// The split of a split-merge plan (pipeline/survey_plan.h) on known
// positions, and the plan file's errors (fast, no pipeline run).
#include "pipeline/survey_plan.h"

#include <algorithm>
#include <filesystem>
#include <set>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// A 8 x 4 lattice of points 1 m apart (x longer), named in a shuffled order.
void Lattice(std::vector<std::array<double, 2>>* pos, std::vector<std::string>* names) {
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      pos->push_back({static_cast<double>(x), static_cast<double>(y)});
      names->push_back("img" + std::to_string(((y * 8 + x) * 11) % 32 + 100));
    }
}

bool InBox(const std::array<double, 2>& p, const std::array<double, 4>& b) {
  return p[0] >= b[0] && p[0] <= b[2] && p[1] >= b[1] && p[1] <= b[3];
}

TEST(SplitPositionsTest, CoresTileThePointsAndCutTheLongerAxisFirst) {
  std::vector<std::array<double, 2>> pos;
  std::vector<std::string> names;
  Lattice(&pos, &names);
  const SplitResult r = SplitPositions(pos, names, 2, 0.0);
  ASSERT_EQ(r.cores.size(), 2u);
  // The first cut is across x (8 m > 4 m), at the median: x = 3.5.
  EXPECT_DOUBLE_EQ(r.cores[0][2], 3.5);
  EXPECT_DOUBLE_EQ(r.cores[1][0], 3.5);
  EXPECT_TRUE(std::isinf(r.cores[0][0]) && std::isinf(r.cores[0][1]) && std::isinf(r.cores[0][3]));
  EXPECT_EQ(r.num_core[0], 16);
  EXPECT_EQ(r.num_core[1], 16);
  // Without overlap, every point is in exactly one part, the one whose core holds it.
  for (size_t i = 0; i < pos.size(); ++i) {
    int count = 0;
    for (size_t k = 0; k < 2; ++k) {
      const bool member =
          std::binary_search(r.members[k].begin(), r.members[k].end(), static_cast<int>(i));
      EXPECT_EQ(member, InBox(pos[i], r.cores[k])) << i;
      count += member;
    }
    EXPECT_EQ(count, 1);
  }
}

TEST(SplitPositionsTest, OverlapTakesTheNeighboursBandAndProportionalCutsBalanceParts) {
  std::vector<std::array<double, 2>> pos;
  std::vector<std::string> names;
  Lattice(&pos, &names);
  // Overlap 1 m: each side takes the next column of the other (x = 3 and 4).
  const SplitResult two = SplitPositions(pos, names, 2, 1.0);
  EXPECT_EQ(two.members[0].size(), 20u);  // x = 0..4 (x = 4 is 0.5 m from the core)
  EXPECT_EQ(two.members[1].size(), 20u);
  // Three parts: 32 points as 10 / 11 / 11 (one third, then halves).
  const SplitResult three = SplitPositions(pos, names, 3, 0.0);
  ASSERT_EQ(three.cores.size(), 3u);
  int total = 0;
  for (int n : three.num_core) {
    EXPECT_GE(n, 10);
    EXPECT_LE(n, 11);
    total += n;
  }
  EXPECT_EQ(total, 32);
}

TEST(SplitPositionsTest, SameInputSameSplitWhateverTheOrder) {
  std::vector<std::array<double, 2>> pos;
  std::vector<std::string> names;
  Lattice(&pos, &names);
  const SplitResult a = SplitPositions(pos, names, 4, 0.5);
  // Reversed input order: the same parts by name.
  std::vector<std::array<double, 2>> rpos(pos.rbegin(), pos.rend());
  std::vector<std::string> rnames(names.rbegin(), names.rend());
  const SplitResult b = SplitPositions(rpos, rnames, 4, 0.5);
  ASSERT_EQ(a.cores.size(), b.cores.size());
  for (size_t k = 0; k < a.cores.size(); ++k) {
    EXPECT_EQ(a.cores[k], b.cores[k]);
    std::set<std::string> na, nb;
    for (int i : a.members[k]) na.insert(names[i]);
    for (int i : b.members[k]) nb.insert(rnames[i]);
    EXPECT_EQ(na, nb) << k;
  }
}

TEST(SurveyPlanOptionsTest, OnePartRuleExactly) {
  SurveyPlanOptions o;
  std::string why;
  EXPECT_FALSE(o.Check(&why));  // neither
  EXPECT_NE(why.find("either"), std::string::npos);
  o.num_parts = 2;
  EXPECT_TRUE(o.Check(&why)) << why;
  o.max_images_per_part = 10;
  EXPECT_FALSE(o.Check(&why));  // both
  o.num_parts = 0;
  o.tile_size_px = 100;
  EXPECT_FALSE(o.Check(&why));
  EXPECT_NE(why.find("tile size"), std::string::npos);
}

TEST(SurveyPlanFileTest, ErrorsNameTheFileAndField) {
  testing::TempDir dir("evortho_plan_file");
  try {
    ReadSurveyPlan(dir.path());
    FAIL() << "no plan.json must throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), dir.Join("plan.json"));
  }
  testing::WriteTextFile(dir.Join("plan.json"),
                         R"({"format": "evortho-plan", "version": 1, "frames_dir": "/x",
                             "gnss_path": "", "camera_path": "", "num_images": 3,
                             "footprint_m": 10, "overlap_m": 10,
                             "grid": {"epsg": 32618, "x0_m": 0, "y0_m": 0,
                                      "resolution_m": 0.1, "width_px": 10,
                                      "tile_size_px": 64}, "parts": []})");
  try {
    ReadSurveyPlan(dir.path());
    FAIL() << "a grid without height must throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "grid.height_px");
  }
}

}  // namespace
}  // namespace evortho

namespace evortho {
namespace {

// The plan picture: cores tinted in their part's colour, tile lines gray,
// images dotted in their core's colour, shared ones ringed black.
TEST(SurveyPlanPictureTest, DrawsCoresTilesAndImages) {
  // 40 x 20 m at 0.1 m (400 x 200 px), tiles of 64 px, two parts cut at 20 m.
  std::vector<std::array<double, 2>> pos;
  std::vector<std::string> names;
  for (int x = 0; x < 8; ++x)
    for (int y = 0; y < 4; ++y) {
      pos.push_back({1000 + 2.5 + 5 * x, 5000 + 2.5 + 5 * y});
      names.push_back("i" + std::to_string(x) + "_" + std::to_string(y));
    }
  const SplitResult split = SplitPositions(pos, names, 2, 3.0);
  SurveyPlan plan;
  plan.grid = {32633, 1000, 5020, 0.1, 400, 200, 64};
  plan.overlap_m = 3;
  for (int k = 0; k < 2; ++k) {
    PlanPart p;
    p.index = k;
    p.core_m = split.cores[k];
    for (int i : split.members[k]) p.images.push_back(names[i]);
    plan.parts.push_back(p);
  }
  const cv::Mat pic = DrawSurveyPlan(plan, pos, names, 200);  // scaled by 1/2
  ASSERT_EQ(pic.size(), cv::Size(200, 100));
  ASSERT_EQ(pic.type(), CV_8UC3);
  // Cores: 70 % white + 30 % colour, away from lines, dots and labels.
  for (int k = 0; k < 2; ++k) {
    const cv::Scalar c = PlanPartColour(k);
    const cv::Vec3b px = pic.at<cv::Vec3b>(3, k == 0 ? 45 : 150);
    for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(px[ch], 0.7 * 255 + 0.3 * c[ch], 2) << k << ch;
  }
  // A tile line at 64 px of the grid = 32 px of the picture, row 3.
  EXPECT_EQ(pic.at<cv::Vec3b>(80, 32), cv::Vec3b(200, 200, 200));
  // Image (1002.5, 5002.5) at grid (25, 175) -> picture (12.5, 87.5): part 0's
  // colour, not shared (x = 2.5 m from a cut at 20 m).
  const cv::Scalar c0 = PlanPartColour(0);
  EXPECT_EQ(pic.at<cv::Vec3b>(88, 12), cv::Vec3b(c0[0], c0[1], c0[2]));
  // An image at x = 17.5 m, within the 3 m overlap of the cut at 20 m: in
  // both parts, ringed.
  const int shared = static_cast<int>(std::count_if(names.begin(), names.end(), [&](auto& n) {
    int c = 0;
    for (const PlanPart& p : plan.parts) c += std::count(p.images.begin(), p.images.end(), n) > 0;
    return c > 1;
  }));
  EXPECT_EQ(shared, 8);  // the columns at 17.5 and 22.5 m
  // Image (1017.5, 5002.5): grid (175, 175) -> picture (88, 88); ring of
  // radius 2 around a dot of radius 1.
  EXPECT_EQ(pic.at<cv::Vec3b>(88, 90), cv::Vec3b(0, 0, 0));
  EXPECT_EQ(pic.at<cv::Vec3b>(88, 88), cv::Vec3b(c0[0], c0[1], c0[2]));
}

}  // namespace
}  // namespace evortho
