// Builds a mosaic with the evortho library: usage `consumer FRAMES_DIR OUT.tif`.
#include <cstdio>
#include <memory>

#include <evortho/evortho.h>

// Receives this build's logs and progress; could also cancel by returning true.
class CountingSink : public evortho::ProgressSink {
 public:
  void Log(evortho::LogLevel level, const std::string& stage, const std::string& message) override {
    if (level >= evortho::LogLevel::kWarning)
      std::fprintf(stderr, "[%s] %s\n", stage.c_str(), message.c_str());
  }
  void Progress(const std::string& stage, int64_t done, int64_t total) override { ++updates; }
  bool IsCancelled() const override { return false; }
  int updates = 0;
};

int main(int argc, char** argv) {
  if (argc != 3) {
    std::fprintf(stderr, "usage: consumer FRAMES_DIR OUT.tif\n");
    return 2;
  }
  // The build's own sink and thread count (evortho::SetSink would set the
  // process-wide sink instead, shared by every call without a context).
  auto sink = std::make_shared<CountingSink>();
  evortho::CallContext context;
  context.sink = sink;
  context.num_threads = 2;

  evortho::BuildOptions options;
  options.mode = evortho::BuildMode::kDirect;  // GNSS + attitude, no SfM
  options.ortho.resolution_m = 0.5;            // coarse: a quick example
  std::string error;
  if (!options.Check(&error)) {
    std::fprintf(stderr, "bad options: %s\n", error.c_str());
    return 1;
  }
  try {
    const evortho::BuildSummary s = evortho::BuildMosaic(context, options, argv[1], argv[2]);
    std::printf("evortho %s: %s, %d x %d px, EPSG:%d, %d frames, %d progress updates\n",
                evortho::Version(), s.ortho.output_path.c_str(), s.ortho.width, s.ortho.height,
                s.ortho.epsg, s.ortho.num_frames_used, sink->updates);
    return s.ortho.epsg > 0 && s.ortho.num_frames_used > 0 ? 0 : 1;
  } catch (const evortho::Error& e) {
    std::fprintf(stderr, "error: %s (file '%s', field '%s')\n", e.what(), e.file().c_str(),
                 e.field().c_str());
    return 1;
  }
}
