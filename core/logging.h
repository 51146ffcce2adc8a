// Logging and progress through one small interface. The CLI renders it as a
// progress bar or JSON lines; library users can replace or silence it.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>

namespace evortho {

enum class LogLevel { kDebug = 0, kInfo = 1, kWarning = 2, kError = 3 };

// "debug", "info", "warning" or "error".
const char* LogLevelName(LogLevel level);

class ProgressSink {
 public:
  virtual ~ProgressSink() = default;
  virtual void Log(LogLevel level, const std::string& stage, const std::string& message) = 0;
  // `done` of `total` units of `stage`; total <= 0 means unknown.
  virtual void Progress(const std::string& stage, int64_t done, int64_t total) = 0;
  // Polled by long loops; return true to stop (they throw evortho::Cancelled).
  virtual bool IsCancelled() const { return false; }
};

// The calling thread's sink: the innermost ScopedSink alive on this thread
// (a library call's own context, core/call_context.h), else the process-wide
// sink (default: plain lines on stderr, level >= info). The returned pointer
// keeps it alive even if another thread calls SetSink.
std::shared_ptr<ProgressSink> Sink();
// Replaces the process-wide sink (null: plain lines on stderr again). Calls
// running under a context of their own are not affected.
void SetSink(std::shared_ptr<ProgressSink> sink);

// Makes `sink` the calling thread's sink (what Sink(), Log() and
// ThrowIfCancelled() use) until destroyed; nests, restoring the previous one.
// `sink` must outlive this object. OpenMP workers do not inherit
// thread-locals: a parallel loop whose body logs or polls cancellation
// installs the sink captured on the calling thread, usually the loop's
// ProgressCounter's:
//   ProgressCounter progress("stage", n);
//   #pragma omp parallel for
//   for (int i = 0; i < n; ++i) { const ScopedSink in_worker(progress.sink()); ... }
class ScopedSink {
 public:
  explicit ScopedSink(const std::shared_ptr<ProgressSink>& sink);
  ScopedSink(std::shared_ptr<ProgressSink>&&) = delete;  // would dangle
  ~ScopedSink();
  ScopedSink(const ScopedSink&) = delete;
  ScopedSink& operator=(const ScopedSink&) = delete;

 private:
  const std::shared_ptr<ProgressSink>* previous_;
};

// A sink that prints plain lines to stderr.
class StderrSink : public ProgressSink {
 public:
  explicit StderrSink(LogLevel min_level = LogLevel::kInfo) : min_level_(min_level) {}
  void Log(LogLevel level, const std::string& stage, const std::string& message) override;
  void Progress(const std::string& stage, int64_t done, int64_t total) override;

 private:
  LogLevel min_level_;
};

void Log(LogLevel level, const std::string& stage, const std::string& message);
inline void LogInfo(const std::string& stage, const std::string& message) {
  Log(LogLevel::kInfo, stage, message);
}
inline void LogWarning(const std::string& stage, const std::string& message) {
  Log(LogLevel::kWarning, stage, message);
}
inline void LogDebug(const std::string& stage, const std::string& message) {
  Log(LogLevel::kDebug, stage, message);
}

// Throws evortho::Cancelled when the sink asks to stop.
void ThrowIfCancelled();

// Thread-safe progress counter for one stage; reports at most ~10 times/s
// to the sink of the thread that constructed it (also from OpenMP workers).
class ProgressCounter {
 public:
  ProgressCounter(std::string stage, int64_t total);
  ~ProgressCounter();
  void Step(int64_t n = 1);  // safe from OpenMP threads
  void Finish();
  // The sink captured at construction: for ScopedSink in OpenMP workers.
  const std::shared_ptr<ProgressSink>& sink() const { return sink_; }

 private:
  std::shared_ptr<ProgressSink> sink_;
  std::string stage_;
  int64_t total_;
  std::atomic<int64_t> done_{0};
  std::atomic<int64_t> last_report_ms_{0};
  std::chrono::steady_clock::time_point start_;
  bool finished_ = false;
};

// Wall-clock timer for stage summaries.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  double ElapsedSeconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Peak resident set size of this process in bytes (Linux), 0 if unknown.
int64_t PeakRssBytes();
// Resident set size of this process now in bytes (/proc/self/statm), 0 if
// unknown: what a stage still holds, beside the peak.
int64_t CurrentRssBytes();

// Builds a message with <<: LogInfo("sfm", Str() << n << " images").
class Str {
 public:
  template <typename T>
  Str& operator<<(const T& v) {
    ss_ << v;
    return *this;
  }
  operator std::string() const { return ss_.str(); }
  std::string str() const { return ss_.str(); }

 private:
  std::ostringstream ss_;
};

}  // namespace evortho
