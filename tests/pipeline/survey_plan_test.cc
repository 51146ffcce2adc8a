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
