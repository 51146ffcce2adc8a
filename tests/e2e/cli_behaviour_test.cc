// CLI behaviour users rely on: JSON log lines, Ctrl-C leaves no output, the
// quality report.
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>

#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;
using testing::CliPath;
using testing::RunCommand;
using testing::SourceDir;
using testing::TempDir;

TEST(Cli, JsonLogLinesAndQualityReport) {
  TempDir tmp;
  const std::string out = tmp.Join("m.tif");
  std::string log;
  ASSERT_EQ(RunCommand("(" + CliPath() + " --log-format json build " + SourceDir() +
                           "/examples/caliterra -o " + out + " --mode direct --resolution 0.5 2>" +
                           tmp.Join("log.jsonl") + ")",
                       &log),
            0)
      << log;
  std::istringstream lines(testing::ReadTextFile(tmp.Join("log.jsonl")));
  std::string line;
  int progress = 0, logs = 0;
  while (std::getline(lines, line)) {
    const auto j = nlohmann::json::parse(line, nullptr, false);
    ASSERT_FALSE(j.is_discarded()) << "not JSON: " << line;
    if (j["type"] == "progress") {
      ++progress;
      EXPECT_TRUE(j.contains("stage") && j.contains("done") && j.contains("total") && j.contains("elapsed")) << line;
    } else {
      ++logs;
      EXPECT_TRUE(j.contains("stage") && j.contains("message") && j.contains("level")) << line;
    }
  }
  EXPECT_GT(progress, 0);
  EXPECT_GT(logs, 0);

  // Report: JSON with the checks, Markdown and pictures beside the mosaic.
  const auto report = nlohmann::json::parse(testing::ReadTextFile(out + ".report.json"));
  EXPECT_EQ(report["images"]["in"], 20);
  EXPECT_EQ(report["output"]["epsg"], 32614);
  EXPECT_GT(report["output"]["covered_area_m2"].get<double>(), 1000.0);
  // Graph-cut seams by default: the refined seams cost less than the score's.
  EXPECT_EQ(report["seams"]["mode"], "graphcut");
  EXPECT_LT(report["seams"]["seam_cost_after"].get<double>(),
            report["seams"]["seam_cost_before"].get<double>());
  ASSERT_TRUE(report["checks"].is_array());
  for (const auto& c : report["checks"])
    EXPECT_TRUE(c["status"] == "green" || c["status"] == "orange" || c["status"] == "red");
  EXPECT_TRUE(fs::exists(out + ".report.md"));
  EXPECT_TRUE(fs::exists(out + ".overlap.png"));
  EXPECT_TRUE(fs::exists(out + ".cameras.png"));
  // Direct mode: nothing registered, and the report says so.
  EXPECT_EQ(report["images"]["registered"], 0);
  EXPECT_EQ(report["mode"], "direct");
}

TEST(Cli, CtrlCStopsCleanlyWithoutPartialOutput) {
  TempDir tmp;
  const std::string out = tmp.Join("m.tif");
  // A 1 cm/px SfM build takes far longer than 4 s; interrupt it.
  const std::string cmd = "(" + CliPath() + " build " + SourceDir() + "/examples/caliterra -o " + out +
                          " --resolution 0.01 --work " + tmp.Join("work") +
                          " & pid=$!; sleep 4; kill -INT $pid; wait $pid; echo rc=$?)";
  std::string log;
  RunCommand(cmd, &log);
  EXPECT_NE(log.find("rc=130"), std::string::npos) << log;
  EXPECT_NE(log.find("cancelled"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(tmp.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

}  // namespace
}  // namespace evortho
