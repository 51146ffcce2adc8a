// Long-run and load: builds through the public API, repeated in one process
// and run concurrently, give the same result as one build and do not grow
// the process (bench/soak_bench runs the 50-build version).
#include <gtest/gtest.h>
#include <malloc.h>

#include <algorithm>
#include <filesystem>
#include <mutex>
#include <regex>
#include <set>
#include <thread>

#include "core/call_context.h"
#include "core/logging.h"
#include "tests/e2e/repro_build.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

TEST(Soak, RepeatedBuildsInOneProcessAreEqualAndDoNotGrow) {
  const testing::ReproScene scene = testing::MakeReproScene(4, 320, 240);
  testing::TempDir tmp("soak");
  constexpr int kRuns = 6;
  testing::BuildChecksums first;
  int64_t heap_first = 0, rss_first = 0, heap_last = 0, rss_last = 0;
  for (int run = 0; run < kRuns; ++run) {
    const std::string dir = tmp.Join("run" + std::to_string(run));
    const testing::BuildChecksums c = testing::BuildAndHash(scene, dir);
    std::filesystem::remove_all(dir);
    // What the process holds, not what glibc keeps cached in its arenas
    // (untrimmed, the RSS flips between two levels 40 MB apart run to run).
    malloc_trim(0);
    heap_last = testing::HeapInUseBytes();
    rss_last = testing::CurrentRssBytes();
    if (run == 0) {
      first = c;
      heap_first = heap_last;
      rss_first = rss_last;
    } else {
      EXPECT_EQ(c.mosaic, first.mosaic) << "run " << run;
      EXPECT_EQ(c.report, first.report) << "run " << run;
    }
  }
  const std::string figures = Str()
                              << "heap in use " << heap_first / 1048576.0 << " -> "
                              << heap_last / 1048576.0 << " MB, RSS " << rss_first / 1048576.0
                              << " -> " << rss_last / 1048576.0 << " MB after run 1 -> " << kRuns;
  // A leak grows the heap in use. The RSS also carries the arenas glibc
  // creates for OpenMP threads as they contend: a one-time step of up to
  // ~5 % after the first run, then flat (bench/soak_bench, 50 runs); on a
  // loaded machine the step was once 9 MB (86 -> 95 MB, heap flat), and
  // with the trims after features and matching 22 MB (91 -> 113 MB, heap
  // 12.01 -> 12.07 MB, a clean-clone CI run), hence the absolute allowance
  // beside the relative one; the heap check above is the leak test.
  RecordProperty("figures", figures);
  EXPECT_LE(heap_last, heap_first * 1.05) << figures;
  EXPECT_LE(rss_last, std::max<double>(rss_first * 1.10, rss_first + (32 << 20))) << figures;
}

TEST(Soak, TwoConcurrentBuildsEqualOneAfterAnother) {
  const testing::ReproScene scene = testing::MakeReproScene(4, 320, 240);
  testing::TempDir tmp("concurrent");
  const testing::BuildChecksums alone = testing::BuildAndHash(scene, tmp.Join("alone"));
  testing::BuildChecksums a, b;
  std::string error_a, error_b;
  auto run = [&](const std::string& dir, testing::BuildChecksums* out, std::string* error) {
    try {
      *out = testing::BuildAndHash(scene, dir);
    } catch (const std::exception& e) {
      *error = e.what();
    }
  };
  std::thread ta(run, tmp.Join("a"), &a, &error_a);
  std::thread tb(run, tmp.Join("b"), &b, &error_b);
  ta.join();
  tb.join();
  ASSERT_EQ(error_a, "");
  ASSERT_EQ(error_b, "");
  EXPECT_EQ(a.mosaic, alone.mosaic);
  EXPECT_EQ(a.report, alone.report);
  EXPECT_EQ(b.mosaic, alone.mosaic);
  EXPECT_EQ(b.report, alone.report);
}

// One build's log: every line as given and with its folder and numbers
// masked (timings differ run to run), the stages that reported progress; it
// sets `cancel` when stage `cancel_at` starts.
class BuildLog : public ProgressSink {
 public:
  explicit BuildLog(std::string dir, std::string cancel_at = "")
      : dir_(std::move(dir)), cancel_at_(std::move(cancel_at)) {}
  void Log(LogLevel level, const std::string& stage, const std::string& message) override {
    std::string masked = message;
    for (size_t at; (at = masked.find(dir_)) != std::string::npos;)
      masked.replace(at, dir_.size(), "DIR");
    masked = std::regex_replace(masked, std::regex("[0-9]+"), "#");
    std::lock_guard<std::mutex> lock(mutex_);
    raw_.push_back(stage + ": " + message);
    masked_.push_back(std::to_string(int(level)) + " " + stage + ": " + masked);
  }
  void Progress(const std::string& stage, int64_t, int64_t) override {
    if (stage == cancel_at_) cancel->store(true);
    std::lock_guard<std::mutex> lock(mutex_);
    stages_.insert(stage);
  }
  // Sorted: lines logged by OpenMP workers come in any order.
  std::vector<std::string> Masked() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::vector<std::string> m = masked_;
    std::sort(m.begin(), m.end());
    return m;
  }
  std::vector<std::string> Raw() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return raw_;
  }
  std::set<std::string> Stages() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return stages_;
  }
  const std::shared_ptr<std::atomic<bool>> cancel = std::make_shared<std::atomic<bool>>(false);

 private:
  const std::string dir_, cancel_at_;
  mutable std::mutex mutex_;
  std::vector<std::string> raw_, masked_;
  std::set<std::string> stages_;
};

// The process-wide sink during a test: counts every call, which must not
// come while each build runs under its own context.
class StraySink : public ProgressSink {
 public:
  void Log(LogLevel, const std::string& stage, const std::string& message) override {
    std::lock_guard<std::mutex> lock(mutex_);
    lines_.push_back(stage + ": " + message);
  }
  void Progress(const std::string& stage, int64_t, int64_t) override {
    std::lock_guard<std::mutex> lock(mutex_);
    lines_.push_back("progress " + stage);
  }
  bool IsCancelled() const override {
    std::lock_guard<std::mutex> lock(mutex_);
    ++polls_;
    return false;
  }
  std::string Report() const {
    std::lock_guard<std::mutex> lock(mutex_);
    std::string r =
        std::to_string(polls_) + " cancellation polls, " + std::to_string(lines_.size()) + " lines";
    for (size_t i = 0; i < lines_.size() && i < 10; ++i) r += "\n  " + lines_[i];
    return r;
  }
  bool Untouched() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return polls_ == 0 && lines_.empty();
  }

 private:
  mutable std::mutex mutex_;
  mutable int polls_ = 0;
  std::vector<std::string> lines_;
};

class ContextBuilds : public ::testing::Test {
 protected:
  // One build alone under its own context: the reference for every test here.
  static void SetUpTestSuite() {
    scene_ = new testing::ReproScene(testing::MakeReproScene(4, 320, 240));
    tmp_ = new testing::TempDir("context_builds");
    const std::string dir = tmp_->Join("alone");
    alone_log_ = new BuildLog(dir);
    CallContext c;
    c.sink = std::shared_ptr<ProgressSink>(alone_log_, [](ProgressSink*) {});
    c.num_threads = 2;
    alone_ = new testing::BuildChecksums(testing::BuildAndHash(c, *scene_, dir));
  }
  static void TearDownTestSuite() {
    delete alone_;
    delete alone_log_;
    delete tmp_;
    delete scene_;
  }
  void SetUp() override { SetSink(stray_); }
  void TearDown() override { SetSink(nullptr); }

  struct Run {
    // A build into tmp/`name` with `threads` OpenMP threads; its log sets
    // the cancel flag when stage `cancel_at` starts.
    Run(const std::string& name, int threads, const std::string& cancel_at = "")
        : log(std::make_shared<BuildLog>(tmp_->Join(name), cancel_at)),
          dir(tmp_->Join(name)),
          threads(threads) {}
    std::shared_ptr<BuildLog> log;
    std::string dir;
    int threads = 0;
    testing::BuildChecksums result;
    bool cancelled = false;
    std::string error;
  };
  static void Start(Run* r) {
    try {
      CallContext c;
      c.sink = r->log;
      c.cancel = r->log->cancel;
      c.num_threads = r->threads;
      r->result = testing::BuildAndHash(c, *scene_, r->dir);
    } catch (const Cancelled&) {
      r->cancelled = true;
    } catch (const std::exception& e) {
      r->error = e.what();
    }
  }

  static testing::ReproScene* scene_;
  static testing::TempDir* tmp_;
  static BuildLog* alone_log_;
  static testing::BuildChecksums* alone_;
  std::shared_ptr<StraySink> stray_ = std::make_shared<StraySink>();
};
testing::ReproScene* ContextBuilds::scene_ = nullptr;
testing::TempDir* ContextBuilds::tmp_ = nullptr;
BuildLog* ContextBuilds::alone_log_ = nullptr;
testing::BuildChecksums* ContextBuilds::alone_ = nullptr;

// Two builds at once on two threads, each with its own sink and thread
// count: the same outputs as one alone, each log holds exactly the lines of
// one build (the alone build's, numbers masked) and none of the other's
// folder, and nothing reaches the process-wide sink.
TEST_F(ContextBuilds, ConcurrentBuildsKeepTheirOwnLogs) {
  Run a("build_a", 1), b("build_b", 2);
  std::thread ta(Start, &a), tb(Start, &b);
  ta.join();
  tb.join();
  ASSERT_EQ(a.error, "");
  ASSERT_EQ(b.error, "");
  ASSERT_FALSE(a.cancelled || b.cancelled);
  EXPECT_EQ(a.result, *alone_);
  EXPECT_EQ(b.result, *alone_);
  ASSERT_FALSE(alone_log_->Masked().empty());
  EXPECT_EQ(a.log->Masked(), alone_log_->Masked());
  EXPECT_EQ(b.log->Masked(), alone_log_->Masked());
  EXPECT_EQ(a.log->Stages(), alone_log_->Stages());
  EXPECT_EQ(b.log->Stages(), alone_log_->Stages());
  for (const std::string& line : a.log->Raw())
    EXPECT_EQ(line.find(b.dir + "/"), std::string::npos) << line;
  for (const std::string& line : b.log->Raw())
    EXPECT_EQ(line.find(a.dir + "/"), std::string::npos) << line;
  EXPECT_TRUE(stray_->Untouched()) << stray_->Report();
}

// Cancelling one of two concurrent builds (its flag, set when its matching
// starts) stops that build with evortho::Cancelled and no mosaic; the other
// runs to the end with the same outputs and log as a build alone.
TEST_F(ContextBuilds, CancellingOneBuildLeavesTheOther) {
  Run a("cancelled", 2, "matching"), b("kept", 2);
  ASSERT_TRUE(alone_log_->Stages().count("matching"));
  std::thread ta(Start, &a), tb(Start, &b);
  ta.join();
  tb.join();
  ASSERT_EQ(a.error, "");
  ASSERT_EQ(b.error, "");
  EXPECT_TRUE(a.cancelled);
  EXPECT_TRUE(a.log->cancel->load());
  EXPECT_FALSE(std::filesystem::exists(a.dir + "/m.tif"));
  EXPECT_FALSE(a.log->Stages().count("ortho"));
  EXPECT_FALSE(b.cancelled);
  EXPECT_FALSE(b.log->cancel->load());
  EXPECT_EQ(b.result, *alone_);
  EXPECT_EQ(b.log->Masked(), alone_log_->Masked());
  EXPECT_TRUE(stray_->Untouched()) << stray_->Report();
}

}  // namespace
}  // namespace evortho
