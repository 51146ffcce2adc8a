// ROS 2 bag (MCAP) reading throughput and memory (issue 14 figures).
//
//   bench_bag write EVENTS PATH [zstd|lz4|none]   synthetic EVT3 bag
//   bench_bag read PATH                           index + stream all events
//   bench_bag seq SEQ PATH                        sequence folder -> bag
//
// `write` makes a bag of EVENTS synthetic events (~10 Mev/s sensor rate, in
// 1 ms EventPacket messages, half of them in EVT3 row runs) plus one small
// image a second, streaming packet by packet. `read` opens it as evortho
// prepare does (index scan, then 10 ms windows through the event reader)
// and prints thread CPU seconds, wall seconds, Mev/s and peak RSS.
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/logging.h"
#include "events/recording.h"
#include "io/event_raw.h"
#include "io/ros2_messages.h"
#include "tests/io/cdr_writer.h"
#include "tests/io/mcap_writer.h"
#include "tests/testing/sequence_bag.h"

using namespace evortho;

namespace {

double CpuNow() {
  timespec ts;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
double WallNow() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// One millisecond of a synthetic 1280x720 stream, ~10 events per us.
void MakePacket(std::mt19937& rng, int64_t t0_us, std::vector<Event>* ev) {
  std::uniform_int_distribution<int> ux(0, 1279 - 24), uy(0, 719), up(0, 1), ulen(2, 12);
  ev->clear();
  for (int64_t t = t0_us; t < t0_us + 1000; ++t) {
    const int y = uy(rng), p = up(rng);
    int x = ux(rng);
    const int len = ulen(rng);
    for (int i = 0; i < len; ++i)
      ev->push_back(
          {t, static_cast<uint16_t>(x + i), static_cast<uint16_t>(y), static_cast<int8_t>(p)});
    for (int i = 0; i < 3; ++i)
      ev->push_back({t, static_cast<uint16_t>(ux(rng)), static_cast<uint16_t>(uy(rng)),
                     static_cast<int8_t>(up(rng))});
  }
}

int Write(int64_t n, const std::string& path, const std::string& compression) {
  testing::McapWriterOptions o;
  o.compression = compression == "none" ? "" : compression;
  o.chunk_target_bytes = 4 << 20;  // rosbag2's MCAP default chunk size is 4 MiB
  testing::McapWriter w(path, o);
  const uint16_t ev_ch = w.AddChannel(
      w.AddSchema("event_camera_msgs/msg/EventPacket", "ros2msg", ""), "/event_camera/events");
  const uint16_t im_ch = w.AddChannel(w.AddSchema("sensor_msgs/msg/CompressedImage", "ros2msg", ""),
                                      "/flir/image_raw/compressed");
  std::mt19937 rng(7);
  std::vector<Event> ev;
  std::vector<uint8_t> png;
  cv::imencode(".png", cv::Mat(16, 16, CV_8UC3, cv::Scalar(90, 120, 150)), png);
  int64_t written = 0;
  uint32_t seq = 0;
  Evt3PacketEncoder encoder;
  for (int64_t t0 = 0; written < n; t0 += 1000) {
    MakePacket(rng, t0, &ev);
    const std::vector<uint16_t> words = encoder.Encode(ev, {});
    RosEventPacket p;
    p.header.stamp.sec = static_cast<int32_t>(t0 / 1000000);
    p.header.stamp.nanosec = static_cast<uint32_t>((t0 % 1000000) * 1000);
    p.width = 1280;
    p.height = 720;
    p.seq = seq;
    p.encoding = "evt3";
    p.events = {reinterpret_cast<const uint8_t*>(words.data()), words.size() * 2};
    const std::vector<uint8_t> cdr = testing::EncodeEventPacket(p);
    w.AddMessage(ev_ch, seq++, static_cast<uint64_t>(t0) * 1000, static_cast<uint64_t>(t0) * 1000,
                 std::string(cdr.begin(), cdr.end()));
    written += static_cast<int64_t>(ev.size());
    if (t0 % 1000000 == 0) {
      RosCompressedImage c;
      c.header.stamp = p.header.stamp;
      c.format = "png";
      c.data = {png.data(), png.size()};
      const std::vector<uint8_t> img = testing::EncodeCompressedImage(c);
      w.AddMessage(im_ch, seq, static_cast<uint64_t>(t0) * 1000, static_cast<uint64_t>(t0) * 1000,
                   std::string(img.begin(), img.end()));
    }
  }
  w.Close();
  std::printf("wrote %s: %lld events\n", path.c_str(), static_cast<long long>(written));
  return 0;
}

int Read(const std::string& path) {
  double c0 = CpuNow(), w0 = WallNow();
  RecordingOptions ro;
  ro.sync = false;
  std::unique_ptr<Recording> rec = OpenRecording(path, ro);
  std::unique_ptr<EventReader> reader = rec->OpenEvents();
  const EventStreamInfo info = reader->Info();
  const double c_index = CpuNow() - c0, w_index = WallNow() - w0;
  c0 = CpuNow();
  w0 = WallNow();
  std::vector<Event> window;
  int64_t count = 0;
  for (int64_t t = info.t_first_us; t <= info.t_last_us; t += 10000) {
    window.clear();
    reader->ReadWindow(t, t + 10000, &window);
    count += static_cast<int64_t>(window.size());
  }
  const double c_read = CpuNow() - c0, w_read = WallNow() - w0;
  std::printf("%s: %lld events (index says %lld), %.1f s of stream\n", path.c_str(),
              static_cast<long long>(count), static_cast<long long>(info.num_events),
              (info.t_last_us - info.t_first_us) * 1e-6);
  std::printf("  index scan : %.2f CPU s, %.2f wall s, %.1f Mev/s (CPU)\n", c_index, w_index,
              count / c_index / 1e6);
  std::printf("  10 ms reads: %.2f CPU s, %.2f wall s, %.1f Mev/s (CPU)\n", c_read, w_read,
              count / c_read / 1e6);
  std::printf("  peak RSS   : %.0f MB\n", PeakRssBytes() / 1048576.0);
  return count == info.num_events ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  SetSink(std::make_shared<StderrSink>(LogLevel::kWarning));
  const std::string mode = argc > 1 ? argv[1] : "";
  try {
    if (mode == "write" && argc >= 4)
      return Write(std::atoll(argv[2]), argv[3], argc > 4 ? argv[4] : "zstd");
    if (mode == "read" && argc >= 3) return Read(argv[2]);
    if (mode == "seq" && argc >= 4) {
      testing::SequenceBagOptions o;
      const int64_t n = testing::WriteSequenceAsBag(argv[2], argv[3], o);
      std::printf("wrote %s: %lld events\n", argv[3], static_cast<long long>(n));
      return 0;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_bag: %s\n", e.what());
    return 1;
  }
  std::fprintf(stderr,
               "usage: bench_bag write EVENTS PATH [zstd|lz4|none] | read PATH | seq SEQ PATH\n");
  return 2;
}
