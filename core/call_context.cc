#include "core/call_context.h"

#ifdef _OPENMP
#include <omp.h>
#endif

#include "core/error.h"

namespace evortho {
namespace {

constexpr int kMaxThreads = 4096;

// The call's sink: forwards to the target, cancelled by the target or the
// call's flag.
class ContextSink : public ProgressSink {
 public:
  ContextSink(std::shared_ptr<ProgressSink> target, std::shared_ptr<const std::atomic<bool>> cancel)
      : target_(std::move(target)), cancel_(std::move(cancel)) {}
  void Log(LogLevel level, const std::string& stage, const std::string& message) override {
    target_->Log(level, stage, message);
  }
  void Progress(const std::string& stage, int64_t done, int64_t total) override {
    target_->Progress(stage, done, total);
  }
  bool IsCancelled() const override {
    return (cancel_ && cancel_->load(std::memory_order_relaxed)) || target_->IsCancelled();
  }

 private:
  std::shared_ptr<ProgressSink> target_;
  std::shared_ptr<const std::atomic<bool>> cancel_;
};

}  // namespace

bool CallContext::Check(std::string* error) const {
  if (num_threads < 0 || num_threads > kMaxThreads) {
    if (error)
      *error = "num_threads must be in [0, " + std::to_string(kMaxThreads) + "], got " +
               std::to_string(num_threads);
    return false;
  }
  return true;
}

ScopedCallContext::ScopedCallContext(const CallContext& context) {
  std::string why;
  if (!context.Check(&why)) throw Error(why, "", "CallContext");
  sink_ = std::make_shared<ContextSink>(context.sink ? context.sink : Sink(), context.cancel);
  scoped_ = std::make_unique<ScopedSink>(sink_);
#ifdef _OPENMP
  if (context.num_threads > 0) {
    saved_threads_ = omp_get_max_threads();
    omp_set_num_threads(context.num_threads);
  }
#endif
}

ScopedCallContext::~ScopedCallContext() {
#ifdef _OPENMP
  if (saved_threads_ > 0) omp_set_num_threads(saved_threads_);
#endif
}

}  // namespace evortho
