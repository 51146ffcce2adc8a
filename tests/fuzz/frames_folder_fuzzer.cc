// libFuzzer target: the frames-folder contract (io/frames_folder.h): a
// folder with two 8x8 JPEGs (a.jpg, b.jpg) and, from the input split at
// "\n====\n", frames.csv, geo.txt and camera.yaml (an empty part = file
// absent). Seeds in corpus/frames_folder/.
#include <cstdlib>
#include <filesystem>

#include <opencv2/imgcodecs.hpp>

#include "io/frames_folder.h"
#include "tests/fuzz/fuzz_util.h"

using namespace evortho;
namespace fs = std::filesystem;

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  setenv("OMP_NUM_THREADS", "1", 0);  // one input at a time, no thread pool
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  static const std::string dir = [] {
    const std::string d = fuzz::TempDir() + "/frames";
    fs::create_directories(d);
    const cv::Mat img(8, 8, CV_8UC3, cv::Scalar(40, 90, 160));
    cv::imwrite(d + "/a.jpg", img);
    cv::imwrite(d + "/b.jpg", img);
    return d;
  }();
  const std::vector<std::string> parts = fuzz::SplitParts(data, size, 3);
  const char* names[] = {"frames.csv", "geo.txt", "camera.yaml"};
  for (size_t i = 0; i < 3; ++i) {
    const fs::path p = fs::path(dir) / names[i];
    std::error_code ec;
    fs::remove(p, ec);
    if (i < parts.size() && !parts[i].empty()) fuzz::WriteTemp(std::string("frames/") + names[i], parts[i]);
  }
  FramesFolderOptions options;
  options.verify_pixels = false;
  options.strict = size % 2 == 1;
  fuzz::Expect([&] {
    FramesFolderSummary summary;
    const Scene scene = LoadFramesFolder(dir, options, &summary);
    if (summary.images_loaded > summary.images_found) fuzz::Fail("more images loaded than found");
  });
  return 0;
}
