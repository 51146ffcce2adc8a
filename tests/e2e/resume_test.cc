// Resuming after a kill (issue 18): a second build with the same work folder
// takes the matches and the SfM result from it and writes the same mosaic
// and report; a changed option, or a truncated / damaged cache file, makes
// it compute again (with a warning for the damaged file) to the same result.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <mutex>

#include <nlohmann/json.hpp>

#include "core/logging.h"
#include "sfm/reconstruction.h"
#include "tests/e2e/repro_build.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;

// Keeps every log line of a build.
class CaptureSink : public ProgressSink {
 public:
  void Log(LogLevel level, const std::string& stage, const std::string& message) override {
    std::lock_guard<std::mutex> lock(mutex_);
    text_ += (level == LogLevel::kWarning ? "W [" : "I [") + stage + "] " + message + "\n";
  }
  void Progress(const std::string&, int64_t, int64_t) override {}
  std::string text() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return text_;
  }

 private:
  mutable std::mutex mutex_;
  std::string text_;
};

struct Build {
  BuildSummary summary;
  uint64_t mosaic = 0;
  std::string report;  // without timings and without "resumed"
  std::string log;
};

Build RunBuild(const testing::ReproScene& scene, const std::string& dir, double ratio = 0.8,
               bool read_cache = true) {
  fs::create_directories(dir);
  BuildOptions o;
  o.ortho.resolution_m = 0.1;
  o.work_dir = dir + "/work";
  o.read_cache = read_cache;
  o.sfm.matching.ratio = ratio;
  auto sink = std::make_shared<CaptureSink>();
  SetSink(sink);
  Build b;
  try {
    b.summary = BuildMosaicFromFrames(o, scene.camera, scene.frames, dir + "/m.tif");
  } catch (...) {
    SetSink(std::make_shared<StderrSink>());
    throw;
  }
  SetSink(std::make_shared<StderrSink>());
  b.log = sink->text();
  b.mosaic = testing::HashMosaic(dir + "/m.tif");
  auto j = nlohmann::json::parse(testing::ReportWithoutTimings(b.summary.report_json_path));
  j.erase("resumed");
  b.report = j.dump(1);
  return b;
}

class Resume : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scene_ = new testing::ReproScene(testing::MakeReproScene());
    tmp_ = new testing::TempDir("resume");
    clean_ = new Build(RunBuild(*scene_, tmp_->Join("clean")));
  }
  static void TearDownTestSuite() {
    delete clean_;
    delete tmp_;
    delete scene_;
  }
  // A copy of the clean build's work folder in `name`/work.
  static std::string CopyOfCleanWork(const std::string& name) {
    const std::string dir = tmp_->Join(name);
    fs::create_directories(dir);
    fs::copy(tmp_->Join("clean/work"), dir + "/work", fs::copy_options::recursive);
    return dir;
  }
  static testing::ReproScene* scene_;
  static testing::TempDir* tmp_;
  static Build* clean_;
};
testing::ReproScene* Resume::scene_ = nullptr;
testing::TempDir* Resume::tmp_ = nullptr;
Build* Resume::clean_ = nullptr;

// Each ctest process runs the clean build once; the cases of a test share it.
TEST_F(Resume, SecondBuildResumesAndDamagedCachesAreRecomputed) {
  ASSERT_EQ(clean_->summary.mode_used, "sfm");
  EXPECT_FALSE(clean_->summary.resumed.any());
  EXPECT_TRUE(fs::exists(tmp_->Join("clean/work/sfm/matches.bin")));
  EXPECT_TRUE(fs::exists(tmp_->Join("clean/work/sfm/result.bin")));
  const std::string dir = CopyOfCleanWork("again");
  const Build again = RunBuild(*scene_, dir);
  EXPECT_TRUE(again.summary.resumed.sfm);
  EXPECT_TRUE(again.summary.resumed.matches);
  EXPECT_GT(again.summary.resumed.saved_seconds, 0);
  EXPECT_NE(again.log.find("resumed: features 12/12, matches "), std::string::npos) << again.log;
  EXPECT_NE(again.log.find("SfM from " + dir + "/work/sfm/result.bin"), std::string::npos)
      << again.log;
  EXPECT_EQ(again.log.find("[bundle]"), std::string::npos) << "SfM ran again:\n" << again.log;
  EXPECT_EQ(again.mosaic, clean_->mosaic);
  EXPECT_EQ(again.report, clean_->report);
  const auto report = nlohmann::json::parse(testing::ReadTextFile(again.summary.report_json_path));
  EXPECT_TRUE(report["resumed"]["sfm"].get<bool>());

  // A truncated SfM cache and a match cache with one byte flipped in the
  // middle: warnings, computed again, the same result.
  const std::string result = dir + "/work/sfm/result.bin", matches = dir + "/work/sfm/matches.bin";
  fs::resize_file(result, fs::file_size(result) / 2);
  {
    std::fstream f(matches, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(static_cast<std::streamoff>(fs::file_size(matches) / 2));
    char c = 0;
    f.read(&c, 1);
    f.seekp(static_cast<std::streamoff>(fs::file_size(matches) / 2));
    c = static_cast<char>(c ^ 0x5a);
    f.write(&c, 1);
  }
  const Build b = RunBuild(*scene_, dir);
  EXPECT_FALSE(b.summary.resumed.sfm);
  EXPECT_FALSE(b.summary.resumed.matches);
  EXPECT_NE(b.log.find("W [sfm] ignoring the SfM cache " + result + " (length"), std::string::npos)
      << b.log;
  EXPECT_NE(b.log.find("W [matching] ignoring the match cache " + matches + " (checksum mismatch)"),
            std::string::npos)
      << b.log;
  EXPECT_EQ(b.mosaic, clean_->mosaic);
  EXPECT_EQ(b.report, clean_->report);
  // Rewritten intact: the next build resumes again.
  const Build next = RunBuild(*scene_, dir);
  EXPECT_TRUE(next.summary.resumed.sfm);
  EXPECT_EQ(next.mosaic, clean_->mosaic);
}

TEST_F(Resume, MatchesAloneChangedOptionsAndNoCache) {
  {
    // No SfM result (killed during the bundle rounds): matches resumed.
    const std::string dir = CopyOfCleanWork("matches_only");
    fs::remove(dir + "/work/sfm/result.bin");
    const Build b = RunBuild(*scene_, dir);
    EXPECT_FALSE(b.summary.resumed.sfm);
    EXPECT_TRUE(b.summary.resumed.matches);
    EXPECT_EQ(b.summary.resumed.features_cached, 12);
    EXPECT_NE(b.log.find("[matching] resumed: "), std::string::npos) << b.log;
    EXPECT_EQ(b.mosaic, clean_->mosaic);
    EXPECT_EQ(b.report, clean_->report);
  }
  {
    const std::string dir = CopyOfCleanWork("ratio");
    const Build b = RunBuild(*scene_, dir, 0.7);
    EXPECT_FALSE(b.summary.resumed.sfm);
    EXPECT_FALSE(b.summary.resumed.matches);
    // Features do not depend on the matcher: still resumed.
    EXPECT_EQ(b.summary.resumed.features_cached, 12);
    EXPECT_NE(b.log.find("is for other inputs or options"), std::string::npos) << b.log;
    EXPECT_NE(b.log.find("[bundle]"), std::string::npos) << b.log;
  }
  {
    const std::string dir = CopyOfCleanWork("no_cache");
    const Build b = RunBuild(*scene_, dir, 0.8, false);
    EXPECT_FALSE(b.summary.resumed.any());
    EXPECT_EQ(b.mosaic, clean_->mosaic);
    EXPECT_EQ(b.report, clean_->report);
  }
}

}  // namespace
}  // namespace evortho
