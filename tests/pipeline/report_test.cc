#include "pipeline/report.h"

#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "pipeline/build.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The report explains every unregistered image: its reason, the pairs
// tried, and a red check when registered images see most of it.
TEST(BuildReport, ListsUnregisteredImagesWithReasonsAndPairsTried) {
  Scene scene;
  BuildSummary s;
  s.mode_used = "sfm";
  s.images_in = 3;
  s.images_registered = 2;
  s.sfm.ran = true;
  s.sfm.success = true;
  s.sfm.unregistered = {"c.jpg"};
  UnregisteredImage u;
  u.name = "c.jpg";
  u.reason = UnregisteredReason::kPnpFailed;
  u.detail = "PnP: 7 inliers of 30";
  u.overlap_with_registered = 0.8;
  u.pairs.push_back({"a.jpg", MatchStage::kUnguided, PairOutcome::kTooFewPutative, 12, 0});
  u.pairs.push_back({"a.jpg", MatchStage::kPriorGuided, PairOutcome::kFailedVerification, 40, 14});
  s.sfm.unregistered_images = {u};
  s.sfm.num_pairs_recovered_by_priors = 3;
  s.sfm.num_pairs_tried_by_priors = 9;
  s.sfm.num_registered_by_pnp = 1;
  testing::TempDir dir("report");
  std::string json_path, md_path;
  WriteBuildReport(s, scene, dir.Join("m.tif"), &json_path, &md_path);
  const std::string md = ReadAll(md_path);
  EXPECT_NE(md.find("not registered by SfM: c.jpg: **PnP failed** (PnP: 7 inliers of 30); "
                    "registered images see 80 % of it"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| c.jpg | a.jpg | guided by direct poses | failed verification | 40 | 14 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("| Unregistered images >= 50 % seen by registered ones | 1: c.jpg | 🔴"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("lost pairs matched again: 3 of 9 verified in bands of the direct poses"),
            std::string::npos);
  EXPECT_NE(md.find("1 left-over images registered by PnP"), std::string::npos);
  const auto j = nlohmann::json::parse(ReadAll(json_path));
  bool red = false;
  for (const auto& c : j["checks"])
    red |=
        c["check"] == "Unregistered images >= 50 % seen by registered ones" && c["status"] == "red";
  EXPECT_TRUE(red);
}

}  // namespace
}  // namespace evortho
