#include "tools/terminal_sink.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <map>
#include <mutex>

#include <nlohmann/json.hpp>

#include "core/logging.h"

namespace evortho::tools {
namespace {

std::atomic<bool> g_cancel{false};
std::atomic<int> g_signal{0};
extern "C" void HandleCancelSignal(int sig) {
  // A second signal stops at once (the exit code still names the signal);
  // temporaries it leaves are removed by the next run (RemoveStaleTemporaries).
  if (g_cancel.load()) std::_Exit(128 + sig);
  g_signal.store(sig);
  g_cancel.store(true);
}

std::mutex g_stage_mutex;
std::string g_last_stage;
void NoteStage(const std::string& stage) {
  std::lock_guard<std::mutex> lock(g_stage_mutex);
  g_last_stage = stage;
}

LogLevel ParseLevel(const std::string& s) {
  if (s == "debug") return LogLevel::kDebug;
  if (s == "warning") return LogLevel::kWarning;
  if (s == "error") return LogLevel::kError;
  return LogLevel::kInfo;
}

class TerminalSink : public ProgressSink {
 public:
  TerminalSink(LogLevel min_level, bool json)
      : min_level_(min_level), json_(json), tty_(isatty(STDERR_FILENO)) {}

  void Log(LogLevel level, const std::string& stage, const std::string& message) override {
    NoteStage(stage);
    if (level < min_level_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    if (json_) {
      nlohmann::json j = {
          {"type", "log"}, {"level", LogLevelName(level)}, {"stage", stage}, {"message", message}};
      std::fprintf(stderr, "%s\n", j.dump().c_str());
      return;
    }
    ClearBar();
    std::fprintf(stderr, "[%s] %s%s%s\n", stage.c_str(),
                 level >= LogLevel::kWarning ? LogLevelName(level) : "",
                 level >= LogLevel::kWarning ? ": " : "", message.c_str());
  }

  void Progress(const std::string& stage, int64_t done, int64_t total) override {
    NoteStage(stage);
    if (min_level_ > LogLevel::kInfo) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    const bool end = total > 0 && done >= total;
    // Finish() repeats the last Step(); report each stage's end once.
    if (end && ended_.count(stage) && ended_[stage] == done) return;
    if (end) ended_[stage] = done;
    if (done == 0) ended_.erase(stage);
    if (done == 0 || !starts_.count(stage)) starts_[stage] = now;
    const double elapsed = std::chrono::duration<double>(now - starts_[stage]).count();
    if (json_) {
      nlohmann::json j = {{"type", "progress"},
                          {"stage", stage},
                          {"done", done},
                          {"total", total},
                          {"elapsed", elapsed}};
      std::fprintf(stderr, "%s\n", j.dump().c_str());
      return;
    }
    if (!tty_) {
      if (end)
        std::fprintf(stderr, "[%s] %lld/%lld done in %.1f s\n", stage.c_str(), (long long)done,
                     (long long)total, elapsed);
      return;
    }
    char line[256];
    if (total > 0) {
      const double frac = std::min(1.0, double(done) / double(total));
      const int width = 30;
      const int filled = static_cast<int>(frac * width);
      std::string bar(filled, '#');
      bar.resize(width, '.');
      const double eta = frac > 0 ? elapsed * (1 - frac) / frac : 0;
      std::snprintf(line, sizeof(line), "\r[%s] [%s] %lld/%lld %3.0f%% %.0fs ETA %.0fs",
                    stage.c_str(), bar.c_str(), (long long)done, (long long)total, frac * 100,
                    elapsed, eta);
    } else {
      std::snprintf(line, sizeof(line), "\r[%s] %lld %.0fs", stage.c_str(), (long long)done,
                    elapsed);
    }
    std::fputs(line, stderr);
    bar_shown_ = true;
    if (end) {
      std::fputs("\n", stderr);
      bar_shown_ = false;
    }
    std::fflush(stderr);
  }

  bool IsCancelled() const override { return g_cancel.load(); }

 private:
  void ClearBar() {
    if (bar_shown_) {
      std::fputs("\r\033[K", stderr);
      bar_shown_ = false;
    }
  }
  LogLevel min_level_;
  bool json_;
  bool tty_;
  bool bar_shown_ = false;
  std::mutex mutex_;
  std::map<std::string, std::chrono::steady_clock::time_point> starts_;
  std::map<std::string, int64_t> ended_;
};

}  // namespace

void InstallTerminalSink(const GlobalOptions& options) {
  LogLevel level = ParseLevel(options.log_level);
  if (options.quiet && level < LogLevel::kWarning) level = LogLevel::kWarning;
  SetSink(std::make_shared<TerminalSink>(level, options.log_format == "json"));
  struct sigaction sa {};
  sa.sa_handler = HandleCancelSignal;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) sigaction(sig, &sa, nullptr);
}

int CancelSignal() { return g_signal.load(); }

std::string LastStage() {
  std::lock_guard<std::mutex> lock(g_stage_mutex);
  return g_last_stage;
}

}  // namespace evortho::tools
