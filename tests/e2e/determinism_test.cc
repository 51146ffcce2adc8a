// Same input, same output: a full build (SfM + mosaic + report) of a small
// synthetic survey gives byte-identical mosaic pixels and the same report
// (timings aside) with 1, 2 and 4 threads. Before FLANN was seeded from the
// descriptors and bundle adjustment ran on one thread, the matches and the
// poses' last bits changed with the thread count and from run to run.
#include <gtest/gtest.h>

#include "tests/e2e/repro_build.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(Determinism, SameMosaicAndReportForOneTwoAndFourThreads) {
  const testing::ReproScene scene = testing::MakeReproScene(5, 400, 300);
  testing::TempDir tmp("determinism");
  const testing::BuildChecksums one = testing::BuildAndHash(scene, tmp.Join("t1"), 1);
  ASSERT_EQ(one.mode_used, "sfm");  // the path with every random choice
  for (int threads : {2, 4}) {
    const testing::BuildChecksums other =
        testing::BuildAndHash(scene, tmp.Join("t" + std::to_string(threads)), threads);
    EXPECT_EQ(other.mosaic, one.mosaic) << threads << " threads";
    EXPECT_EQ(other.report, one.report) << threads << " threads";
  }
}

}  // namespace
}  // namespace evortho
