// Per-call context (core/call_context.h): sinks, cancellation and OpenMP
// thread counts of two calls on two threads stay apart.
#include "core/call_context.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <condition_variable>
#include <mutex>
#include <thread>
#include <vector>

#include "core/error.h"

namespace evortho {
namespace {

class RecordingSink : public ProgressSink {
 public:
  void Log(LogLevel, const std::string& stage, const std::string& message) override {
    std::lock_guard<std::mutex> lock(mutex_);
    lines_.push_back(stage + ": " + message);
  }
  void Progress(const std::string& stage, int64_t done, int64_t total) override {
    std::lock_guard<std::mutex> lock(mutex_);
    progress_.push_back(stage);
  }
  std::vector<std::string> lines() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return lines_;
  }
  size_t num_progress() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return progress_.size();
  }

 private:
  mutable std::mutex mutex_;
  std::vector<std::string> lines_, progress_;
};

// Both threads wait here until both arrived (std::barrier is C++20).
class Rendezvous {
 public:
  void ArriveAndWait() {
    std::unique_lock<std::mutex> lock(mutex_);
    if (++arrived_ == 2) cv_.notify_all();
    cv_.wait(lock, [&] { return arrived_ >= 2; });
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  int arrived_ = 0;
};

// Replaces the process-wide sink for one test.
class ProcessSink {
 public:
  ProcessSink() : sink(std::make_shared<RecordingSink>()) { SetSink(sink); }
  ~ProcessSink() { SetSink(nullptr); }
  std::shared_ptr<RecordingSink> sink;
};

TEST(CallContext, ScopedSinkNestsAndRestores) {
  ProcessSink process;
  auto outer = std::make_shared<RecordingSink>();
  auto inner = std::make_shared<RecordingSink>();
  std::shared_ptr<ProgressSink> outer_base = outer, inner_base = inner;
  {
    const ScopedSink a(outer_base);
    LogInfo("t", "outer 1");
    {
      const ScopedSink b(inner_base);
      LogInfo("t", "inner");
      EXPECT_EQ(Sink(), inner_base);
    }
    LogInfo("t", "outer 2");
  }
  LogInfo("t", "process");
  EXPECT_EQ(outer->lines(), (std::vector<std::string>{"t: outer 1", "t: outer 2"}));
  EXPECT_EQ(inner->lines(), (std::vector<std::string>{"t: inner"}));
  EXPECT_EQ(process.sink->lines(), (std::vector<std::string>{"t: process"}));
}

TEST(CallContext, NullSinkFallsBackToTheProcessSink) {
  ProcessSink process;
  auto flag = std::make_shared<std::atomic<bool>>(false);
  CallContext c;
  c.cancel = flag;
  {
    const ScopedCallContext scoped(c);
    LogInfo("t", "line");
    EXPECT_NO_THROW(ThrowIfCancelled());
    flag->store(true);
    EXPECT_THROW(ThrowIfCancelled(), Cancelled);
  }
  EXPECT_NO_THROW(ThrowIfCancelled());  // the flag cancels only its call
  EXPECT_EQ(process.sink->lines(), (std::vector<std::string>{"t: line"}));
}

TEST(CallContext, InvalidThreadCountIsRefused) {
  CallContext c;
  c.num_threads = -1;
  std::string why;
  EXPECT_FALSE(c.Check(&why));
  EXPECT_NE(why.find("num_threads"), std::string::npos) << why;
  EXPECT_THROW(ScopedCallContext scoped(c), Error);
  c.num_threads = 3;
  EXPECT_TRUE(c.Check(&why));
}

// OpenMP keeps nthreads-var per thread: two calls at the same time with 1
// and 3 threads each get their own team size, and the former setting comes
// back afterwards.
TEST(CallContext, ThreadCountsOfConcurrentCallsStayApart) {
  const int main_threads = omp_get_max_threads();
  Rendezvous both_set, both_ran;
  int team[2] = {0, 0}, inside[2] = {0, 0}, after[2] = {0, 0}, before[2] = {0, 0};
  auto call = [&](int k, int threads) {
    before[k] = omp_get_max_threads();
    {
      CallContext c;
      c.num_threads = threads;
      const ScopedCallContext scoped(c);
      both_set.ArriveAndWait();  // both settings are in place now
      inside[k] = omp_get_max_threads();
#pragma omp parallel
      {
#pragma omp single
        team[k] = omp_get_num_threads();
      }
      both_ran.ArriveAndWait();
    }
    after[k] = omp_get_max_threads();
  };
  std::thread a(call, 0, 1), b(call, 1, 3);
  a.join();
  b.join();
  EXPECT_EQ(inside[0], 1);
  EXPECT_EQ(inside[1], 3);
  EXPECT_EQ(team[0], 1);
  EXPECT_EQ(team[1], 3);
  EXPECT_EQ(after[0], before[0]);
  EXPECT_EQ(after[1], before[1]);
  EXPECT_EQ(omp_get_max_threads(), main_threads);
}

// A ProgressCounter reports to the sink of the thread that made it, also
// from OpenMP workers; workers log to the call's sink once they install it.
TEST(CallContext, OpenMpWorkersUseTheCapturedSink) {
  ProcessSink process;
  auto mine = std::make_shared<RecordingSink>();
  CallContext c;
  c.sink = mine;
  c.num_threads = 3;
  constexpr int kN = 64;
  {
    const ScopedCallContext scoped(c);
    ProgressCounter progress("loop", kN);
#pragma omp parallel for schedule(dynamic, 1)
    for (int i = 0; i < kN; ++i) {
      const ScopedSink in_worker(progress.sink());
      LogDebug("loop", "item");
      progress.Step();
    }
    progress.Finish();
  }
  EXPECT_EQ(mine->lines().size(), static_cast<size_t>(kN));
  EXPECT_GE(mine->num_progress(), 2u);  // start and finish at least
  EXPECT_TRUE(process.sink->lines().empty());
  EXPECT_EQ(process.sink->num_progress(), 0u);
}

}  // namespace
}  // namespace evortho
