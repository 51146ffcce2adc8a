// Event (or any) frames against the simulator's true intensity, per folder
// (pipeline/frame_quality.h: per-frame affine intensity fit, then PSNR/SSIM
// over the pixels the RGB remap covers, eroded 2 px; the first frame skipped).
// Usage: eval_frames SEQ LABEL=PREP/FOLDER [LABEL=PREP/FOLDER ...]
// Prints one Markdown row per folder: | SEQ | LABEL | PSNR | SSIM | frames |.
#include <cstdio>
#include <string>

#include "pipeline/frame_quality.h"

using namespace evortho;

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: eval_frames SEQ LABEL=PREP/FOLDER [...]\n");
    return 2;
  }
  const std::string seq = argv[1];
  std::string name = seq;
  while (!name.empty() && name.back() == '/') name.pop_back();
  name = name.substr(name.find_last_of('/') + 1);
  try {
    for (int i = 2; i < argc; ++i) {
      const std::string arg = argv[i];
      const size_t eq = arg.find('=');
      const std::string label = eq == std::string::npos ? arg : arg.substr(0, eq);
      const std::string folder = eq == std::string::npos ? arg : arg.substr(eq + 1);
      const FrameQualitySummary q = EvaluateFrames(FrameQualityOptions(), folder, seq);
      std::printf("| %s | %s | %.2f | %.3f | %zu |\n", name.c_str(), label.c_str(), q.mean_psnr_db,
                  q.mean_ssim, q.frames.size());
      std::fflush(stdout);
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "eval_frames: %s\n", e.what());
    return 1;
  }
  return 0;
}
