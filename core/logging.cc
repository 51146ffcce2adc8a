#include "core/logging.h"

#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <mutex>

#include "core/error.h"

namespace evortho {
namespace {
std::mutex& SinkMutex() {
  static std::mutex m;
  return m;
}
std::shared_ptr<ProgressSink>& SinkPtr() {
  static std::shared_ptr<ProgressSink> sink = std::make_shared<StderrSink>();
  return sink;
}
// The innermost ScopedSink of this thread (null: the process-wide sink). A
// pointer to the caller's shared_ptr: installing one costs no reference count.
thread_local const std::shared_ptr<ProgressSink>* t_sink = nullptr;
}  // namespace

std::shared_ptr<ProgressSink> Sink() {
  if (t_sink) return *t_sink;
  std::lock_guard<std::mutex> lock(SinkMutex());
  return SinkPtr();
}

ScopedSink::ScopedSink(const std::shared_ptr<ProgressSink>& sink) : previous_(t_sink) {
  EVORTHO_CHECK(sink != nullptr);
  t_sink = &sink;
}

ScopedSink::~ScopedSink() { t_sink = previous_; }

void SetSink(std::shared_ptr<ProgressSink> sink) {
  std::lock_guard<std::mutex> lock(SinkMutex());
  SinkPtr() = sink ? std::move(sink) : std::make_shared<StderrSink>();
}

void StderrSink::Log(LogLevel level, const std::string& stage, const std::string& message) {
  if (level < min_level_) return;
  std::fprintf(stderr, "[%s] %s%s%s\n", stage.c_str(),
               level >= LogLevel::kWarning ? LogLevelName(level) : "",
               level >= LogLevel::kWarning ? ": " : "", message.c_str());
}

void StderrSink::Progress(const std::string& stage, int64_t done, int64_t total) {
  if (min_level_ > LogLevel::kInfo) return;
  if (total > 0 && done < total) return;  // plain mode: only the end line
  std::fprintf(stderr, "[%s] %lld/%lld done\n", stage.c_str(), static_cast<long long>(done),
               static_cast<long long>(total));
}

const char* LogLevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kDebug:
      return "debug";
    case LogLevel::kInfo:
      return "info";
    case LogLevel::kWarning:
      return "warning";
    case LogLevel::kError:
      return "error";
  }
  return "?";
}

void Log(LogLevel level, const std::string& stage, const std::string& message) {
  if (t_sink) return (*t_sink)->Log(level, stage, message);
  Sink()->Log(level, stage, message);
}

void ThrowIfCancelled() {
  if (t_sink ? (*t_sink)->IsCancelled() : Sink()->IsCancelled()) throw Cancelled();
}

ProgressCounter::ProgressCounter(std::string stage, int64_t total)
    : sink_(Sink()),
      stage_(std::move(stage)),
      total_(total),
      start_(std::chrono::steady_clock::now()) {
  sink_->Progress(stage_, 0, total_);
}

ProgressCounter::~ProgressCounter() {
  if (!finished_) Finish();
}

void ProgressCounter::Step(int64_t n) {
  const int64_t done = done_.fetch_add(n) + n;
  const int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                             std::chrono::steady_clock::now() - start_)
                             .count();
  int64_t last = last_report_ms_.load();
  if (now_ms - last >= 100 && last_report_ms_.compare_exchange_strong(last, now_ms)) {
    sink_->Progress(stage_, done, total_);
  }
}

void ProgressCounter::Finish() {
  finished_ = true;
  sink_->Progress(stage_, total_ > 0 ? total_ : done_.load(), total_ > 0 ? total_ : done_.load());
}

int64_t CurrentRssBytes() {
  std::FILE* f = std::fopen("/proc/self/statm", "r");
  if (!f) return 0;
  long long pages_total = 0, pages_resident = 0;
  const int n = std::fscanf(f, "%lld %lld", &pages_total, &pages_resident);
  std::fclose(f);
  if (n != 2) return 0;
  return static_cast<int64_t>(pages_resident) * sysconf(_SC_PAGESIZE);
}

int64_t PeakRssBytes() {
  struct rusage usage;
  if (getrusage(RUSAGE_SELF, &usage) != 0) return 0;
  return static_cast<int64_t>(usage.ru_maxrss) * 1024;
}

}  // namespace evortho
