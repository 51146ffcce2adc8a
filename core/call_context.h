// Per-call context (issue 16): what one library call logs to, what cancels
// it and how many threads it uses, so that two calls in one process (two
// builds on two threads) keep their logs, cancellation and thread counts
// apart. Without one, a call uses the process-wide sink (SetSink) and the
// calling thread's OpenMP setting, as the CLI does.
#pragma once

#include <atomic>
#include <memory>
#include <string>

#include "core/logging.h"

namespace evortho {

struct CallContext {
  // Receives this call's logs and progress and is polled for cancellation;
  // null: the calling thread's sink (the process-wide one unless an outer
  // context is active).
  std::shared_ptr<ProgressSink> sink;
  // Set to true from any thread to cancel this call only: it throws
  // evortho::Cancelled at its next poll (within about one image, tile or
  // solver iteration). Null: only the sink cancels.
  std::shared_ptr<const std::atomic<bool>> cancel;
  // OpenMP threads of this call's parallel loops; 0: the calling thread's
  // setting (omp_get_max_threads()). Options that name their own count
  // (e.g. OrthoOptions::num_threads) still win. OpenCV's internal thread
  // pool is process-wide and not set here.
  int num_threads = 0;

  bool Check(std::string* error) const;
};

// Installs `context` on the calling thread until destroyed: Sink(), Log(),
// ThrowIfCancelled() and ProgressCounter use its sink, omp_get_max_threads()
// returns its thread count (OpenMP keeps that setting per thread, so other
// threads' calls are not affected); the former sink and count come back on
// destruction. Throws evortho::Error for an invalid context.
class ScopedCallContext {
 public:
  explicit ScopedCallContext(const CallContext& context);
  ~ScopedCallContext();
  ScopedCallContext(const ScopedCallContext&) = delete;
  ScopedCallContext& operator=(const ScopedCallContext&) = delete;

 private:
  std::shared_ptr<ProgressSink> sink_;  // forwards to context.sink, adds context.cancel
  std::unique_ptr<ScopedSink> scoped_;
  int saved_threads_ = 0;  // 0: not changed
};

}  // namespace evortho
