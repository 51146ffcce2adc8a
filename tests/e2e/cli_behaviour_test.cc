// CLI behaviour users rely on: JSON log lines, Ctrl-C / SIGTERM / SIGHUP
// leave no output, -o never destroys anything, numeric options are checked,
// the quality report.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <sstream>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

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
      EXPECT_TRUE(j.contains("stage") && j.contains("done") && j.contains("total") &&
                  j.contains("elapsed"))
          << line;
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
  const std::string cmd = "(" + CliPath() + " build " + SourceDir() + "/examples/caliterra -o " +
                          out + " --resolution 0.01 --work " + tmp.Join("work") +
                          " & pid=$!; sleep 4; kill -INT $pid; wait $pid; echo rc=$?)";
  std::string log;
  RunCommand(cmd, &log);
  EXPECT_NE(log.find("rc=130"), std::string::npos) << log;
  EXPECT_NE(log.find("cancelled"), std::string::npos) << log;
  EXPECT_FALSE(fs::exists(out));
  for (const auto& e : fs::directory_iterator(tmp.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

// A frames folder of three caliterra images (copies: a regression must not
// destroy the repository's example).
std::string CopyFrames(const TempDir& tmp, int n = 3) {
  const std::string dir = tmp.Join("frames");
  fs::create_directories(dir);
  for (int i = 0; i < n; ++i) {
    const std::string name = "IMG_93" + std::to_string(62 + i) + ".jpg";
    fs::copy_file(SourceDir() + "/examples/caliterra/" + name, dir + "/" + name);
  }
  return dir;
}

std::vector<std::string> Listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST(Cli, OutputsThatWouldDestroySomethingAreRefusedBeforeAnyWork) {
  TempDir tmp;
  const std::string frames = CopyFrames(tmp);
  const std::string image = frames + "/IMG_9362.jpg";
  const std::string image_bytes = testing::ReadTextFile(image);
  const std::vector<std::string> before = Listing(frames);
  struct Case {
    std::string output, extra, expect;
  };
  const std::vector<Case> cases = {
      {"/dev/null", "", "character device"},
      {image, "", "would replace an input file"},
      {image, "--force --overwrite", "would replace an input file"},
      {frames, "", "is a folder"},
      {tmp.path(), "", "is a folder"},
      {frames + "/m.tif", "", "inside the input folder"},
      {tmp.Join("missing/m.tif"), "", "output folder does not exist"},
  };
  for (const Case& c : cases) {
    std::string log;
    const int rc = RunCommand(
        CliPath() + " build " + frames + " -o " + c.output + " --mode direct " + c.extra, &log);
    EXPECT_EQ(rc, 1) << c.output << ": " << log;
    EXPECT_NE(log.find(c.expect), std::string::npos) << c.output << ": " << log;
    EXPECT_EQ(log.find("[load]"), std::string::npos) << "work started before the check: " << log;
  }
  EXPECT_EQ(testing::ReadTextFile(image), image_bytes);
  EXPECT_EQ(Listing(frames), before);
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
}

TEST(Cli, ExistingFileReplacedOnlyWhenItIsAnEarlierMosaicOrWithOverwrite) {
  TempDir tmp;
  const std::string notes = tmp.Join("notes.txt");
  testing::WriteTextFile(notes, "my notes");
  std::string log;
  // The frames folder is missing: a run that passes the output check fails
  // right after it, before writing anything.
  const std::string missing = tmp.Join("no_frames");
  EXPECT_EQ(RunCommand(CliPath() + " build " + missing + " -o " + notes, &log), 1);
  EXPECT_NE(log.find("--overwrite to replace it"), std::string::npos) << log;
  EXPECT_EQ(RunCommand(CliPath() + " build " + missing + " -o " + notes + " --overwrite", &log), 1);
  EXPECT_NE(log.find("frames folder not found"), std::string::npos) << log;
  testing::WriteTextFile(tmp.Join("old.tif"), std::string("II*\0", 4));
  EXPECT_EQ(RunCommand(CliPath() + " build " + missing + " -o " + tmp.Join("old.tif"), &log), 1);
  EXPECT_NE(log.find("frames folder not found"), std::string::npos) << log;
  EXPECT_EQ(testing::ReadTextFile(notes), "my notes");
}

TEST(Cli, NumericOptionsRejectNanInfAndOutOfRangeWithTheRange) {
  TempDir tmp;
  testing::WriteTextFile(tmp.Join("a.png"), "");
  const std::string build = CliPath() + " build " + tmp.path() + " -o " + tmp.Join("m.tif");
  const std::vector<std::pair<std::string, std::string>> cases = {
      {build + " --ground-alt nan",
       "--ground-alt: must be a finite number in [-1000, 20000] m, got 'nan'"},
      {build + " --ground-alt 1e9", "--ground-alt: must be in [-1000, 20000] m"},
      {build + " --gnss-sigma inf", "--gnss-sigma: must be a finite number in (0, 1000] m"},
      {build + " --gnss-sigma 0", "--gnss-sigma: must be in (0, 1000] m"},
      {build + " --tile-size 8192", "--tile-size: must be a multiple of 16 in [64, 4096]"},
      {build + " --gnss-bias-knots -1", "--gnss-bias-knots: must be in [0, 1e+06] s"},
      {build + " --resolution nan", "--resolution: must be a number of metres in (0, 1000]"},
      {CliPath() + " simulate -o " + tmp.Join("s") + " --altitude nan",
       "--altitude: must be a finite number"},
      {CliPath() + " sync " + tmp.path() + " --period -inf",
       "--period: must be a finite number in (0, 10] s"},
      {CliPath() + " eval " + tmp.Join("a.png") + " -r " + tmp.Join("a.png") + " --elevated nan",
       "--elevated: must be a finite number in [0, 1000] m"},
  };
  for (const auto& [cmd, expect] : cases) {
    std::string log;
    EXPECT_NE(RunCommand(cmd, &log), 0) << cmd;
    EXPECT_NE(log.find(expect), std::string::npos) << cmd << "\n" << log;
  }
  // --threads beyond the cores: capped, with a warning.
  std::string log;
  RunCommand(CliPath() + " --threads 9999 build " + tmp.Join("none") + " -o " + tmp.Join("m.tif"),
             &log);
  EXPECT_NE(log.find("--threads 9999 exceeds the"), std::string::npos) << log;
}

// Three small nadir frames with attitude and a camera: a direct build needs
// no image motion, so the ortho stage starts within a second or two.
std::string SyntheticFrames(const TempDir& tmp) {
  const std::string dir = tmp.Join("syn");
  fs::create_directories(dir);
  std::string geo = "file,lat,lon,alt,yaw,pitch,roll\n";
  for (int i = 0; i < 3; ++i) {
    cv::Mat img(120, 160, CV_8UC1);
    cv::RNG(i + 1).fill(img, cv::RNG::UNIFORM, 0, 256);
    cv::imwrite(dir + "/" + std::to_string(i) + ".png", img);
    geo +=
        std::to_string(i) + ".png," + std::to_string(39.95 + 0.00018 * i) + ",-75.19,100,0,-90,0\n";
  }
  testing::WriteTextFile(dir + "/geo.csv", geo);
  testing::WriteTextFile(
      dir + "/camera.yaml",
      "cam0: {camera_model: pinhole, intrinsics: [160, 160, 80, 60], resolution: [160, 120]}\n");
  return dir;
}

// Starts a direct build at 1 cm/px (10k x 11k px), waits until the mosaic's
// temporary file exists (the ortho stage is writing), sends `signal`, and
// returns the log with the exit status as "rc=N".
std::string InterruptWhileWriting(const TempDir& tmp, const std::string& frames,
                                  const std::string& signal) {
  const std::string out = tmp.Join("m.tif");
  const std::string cmd =
      "(" + CliPath() + " build " + frames + " -o " + out +
      " --mode direct --ground-alt 0 --resolution 0.01 & pid=$!; for i in $(seq 600); do "
      "ls -a " +
      tmp.path() +
      " | grep -q '^\\.m\\.tif\\.tmp' && break; sleep 0.1; done; "
      "kill -" +
      signal + " $pid; wait $pid; echo rc=$?)";
  std::string log;
  RunCommand(cmd, &log);
  return log;
}

TEST(Cli, SigtermAndSighupCancelCleanlyWhileWriting) {
  TempDir tmp;
  const std::string frames = SyntheticFrames(tmp);
  for (const auto& [signal, rc] : {std::make_pair("TERM", 143), std::make_pair("HUP", 129)}) {
    const std::string log = InterruptWhileWriting(tmp, frames, signal);
    EXPECT_NE(log.find("rc=" + std::to_string(rc)), std::string::npos) << log;
    EXPECT_NE(log.find(std::string("cancelled by SIG") + signal + " during stage"),
              std::string::npos)
        << log;
    EXPECT_FALSE(fs::exists(tmp.Join("m.tif")));
    for (const std::string& name : Listing(tmp.path()))
      EXPECT_EQ(name.find(".tmp"), std::string::npos) << signal << ": " << name;
  }
}

TEST(Cli, TemporaryLeftBySigkillIsRemovedByTheNextRun) {
  TempDir tmp;
  const std::string frames = SyntheticFrames(tmp);
  const std::string log = InterruptWhileWriting(tmp, frames, "KILL");
  EXPECT_NE(log.find("rc=137"), std::string::npos) << log;
  std::string stale;
  for (const std::string& name : Listing(tmp.path()))
    if (name.find(".m.tif.tmp") == 0) stale = name;
  ASSERT_FALSE(stale.empty()) << "SIGKILL left no temporary to clean up";
  std::string rerun;
  ASSERT_EQ(RunCommand(CliPath() + " build " + frames + " -o " + tmp.Join("m.tif") +
                           " --mode direct --ground-alt 0 --resolution 0.5",
                       &rerun),
            0)
      << rerun;
  EXPECT_NE(rerun.find("removed " + tmp.Join(stale) + ", a temporary file left by a killed run"),
            std::string::npos)
      << rerun;
  for (const std::string& name : Listing(tmp.path()))
    EXPECT_EQ(name.find(".tmp"), std::string::npos) << name;
}

// SIGKILL once the SfM result is cached (the ortho stage is running): the
// rerun takes features, matches and SfM from the work folder, says so, and
// writes the same mosaic as a clean run.
TEST(Cli, RerunAfterSigkillResumesFromTheWorkFolder) {
  TempDir tmp;
  const std::string frames = CopyFrames(tmp, 3);
  const std::string build = CliPath() + " build " + frames + " --resolution 0.05";
  std::string clean_log;
  ASSERT_EQ(RunCommand(build + " -o " + tmp.Join("clean.tif") + " --work " + tmp.Join("clean.work"),
                       &clean_log),
            0)
      << clean_log;
  const std::string work = tmp.Join("work");
  std::string log;
  RunCommand(
      "(" + build + " -o " + tmp.Join("m.tif") + " --work " + work +
          " & pid=$!; for i in $(seq 1200); do " + "test -e " + work +
          "/sfm/result.bin && break; sleep 0.05; done; kill -KILL $pid; wait $pid; echo rc=$?)",
      &log);
  ASSERT_NE(log.find("rc=137"), std::string::npos) << log;
  ASSERT_FALSE(fs::exists(tmp.Join("m.tif"))) << "killed too late: " << log;
  std::string rerun;
  ASSERT_EQ(RunCommand(build + " -o " + tmp.Join("m.tif") + " --work " + work, &rerun), 0) << rerun;
  EXPECT_NE(rerun.find("resumed: features 3/3, matches "), std::string::npos) << rerun;
  EXPECT_NE(rerun.find("SfM from " + work + "/sfm/result.bin (saved "), std::string::npos) << rerun;
  EXPECT_EQ(rerun.find("[bundle]"), std::string::npos) << "SfM ran again: " << rerun;
  EXPECT_EQ(testing::ReadTextFile(tmp.Join("m.tif")), testing::ReadTextFile(tmp.Join("clean.tif")));
  const auto report = nlohmann::json::parse(testing::ReadTextFile(tmp.Join("m.tif.report.json")));
  EXPECT_TRUE(report["resumed"]["sfm"].get<bool>());
}

}  // namespace
}  // namespace evortho
