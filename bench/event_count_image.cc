// Event-count image of a recording (for docs/events.md): per pixel the
// number of events, ON in green and OFF in magenta, scaled so that the 99th
// percentile of non-zero counts is full brightness.
//
//   event_count_image RECORDING OUT.png [t0_us t1_us]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <vector>

#include "core/error.h"
#include "io/event_reader.h"
#include "io/image_io.h"

int main(int argc, char** argv) {
  using namespace evortho;
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s RECORDING OUT.png [t0_us t1_us]\n", argv[0]);
    return 2;
  }
  try {
    auto reader = OpenEventReader(argv[1]);
    const EventStreamInfo info = reader->Info();
    const int64_t t0 = argc > 4 ? std::atoll(argv[3]) : info.t_first_us;
    const int64_t t1 = argc > 4 ? std::atoll(argv[4]) : info.t_last_us + 1;
    const int w = info.geometry.width, h = info.geometry.height;
    if (w <= 0 || h <= 0) throw Error("recording has no geometry", argv[1]);
    std::vector<int> on(w * h, 0), off(w * h, 0);
    std::vector<Event> events;
    int64_t n = 0;
    for (int64_t a = t0; a < t1; a += 10'000) {
      events.clear();
      reader->ReadWindow(a, std::min(t1, a + 10'000), &events);
      for (const Event& e : events) (e.p ? on : off)[e.y * w + e.x]++;
      n += static_cast<int64_t>(events.size());
    }
    std::vector<int> nz;
    for (int i = 0; i < w * h; ++i)
      if (on[i] + off[i] > 0) nz.push_back(std::max(on[i], off[i]));
    int scale = 1;
    if (!nz.empty()) {
      std::nth_element(nz.begin(), nz.begin() + nz.size() * 99 / 100, nz.end());
      scale = std::max(1, nz[nz.size() * 99 / 100]);
    }
    cv::Mat img(h, w, CV_8UC3, cv::Scalar(0, 0, 0));
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        const int i = y * w + x;
        const int g = std::min(255, on[i] * 255 / scale);
        const int m = std::min(255, off[i] * 255 / scale);
        img.at<cv::Vec3b>(y, x) = cv::Vec3b(m, g, m);  // BGR
      }
    }
    WriteImageAtomic(argv[2], img);
    std::printf("%s: %lld events (%s, %dx%d) -> %s\n", argv[1], static_cast<long long>(n),
                info.format.c_str(), w, h, argv[2]);
  } catch (const Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
  return 0;
}
