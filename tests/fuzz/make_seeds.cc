// Writes the hand-made part of the fuzz seed corpus (HDF5 event files, MCAP
// bags, CDR messages) with evortho's own writers, deterministically:
//   cmake --build build --target fuzz_make_seeds
//   build/tests/fuzz/fuzz_make_seeds tests/fuzz/corpus
// Not run by CI; the output is committed (see corpus/README.md).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/event_raw.h"
#include "io/events_h5.h"
#include "tests/io/cdr_writer.h"
#include "tests/io/m3ed_writer.h"
#include "tests/io/mcap_writer.h"

using namespace evortho;
namespace fs = std::filesystem;

namespace {

std::string Str(const std::vector<uint8_t>& v) { return std::string(v.begin(), v.end()); }

void WriteFile(const fs::path& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::vector<Event> SomeEvents(int n, int width, int height) {
  std::vector<Event> e(n);
  for (int i = 0; i < n; ++i) e[i] = {500 + i * 37 + (i / 10) * 900, uint16_t((i * 7) % width),
                                      uint16_t((i * 5) % height), int8_t(i % 2)};
  return e;
}

RosHeader Hdr(int i) {
  RosHeader h;
  h.stamp.sec = 1700000000 + i;
  h.stamp.nanosec = 250000000u * (i % 4);
  h.frame_id = "cam";
  return h;
}

// The seven message types, serialized.
std::vector<std::pair<RosType, std::vector<uint8_t>>> Messages(const testing::CdrWriterOptions& o,
                                                               const std::vector<uint8_t>& evt3,
                                                               const std::vector<uint8_t>& pixels) {
  std::vector<std::pair<RosType, std::vector<uint8_t>>> out;
  out.push_back({RosType::kHeader, testing::EncodeHeader(Hdr(0), o)});
  RosImu imu;
  imu.header = Hdr(1);
  imu.angular_velocity_rad_s = {0.01, -0.02, 0.3};
  imu.linear_acceleration_m_s2 = {0.1, 0.2, 9.81};
  imu.orientation_covariance[0] = -1;
  out.push_back({RosType::kImu, testing::EncodeImu(imu, o)});
  RosNavSatFix fix;
  fix.header = Hdr(2);
  fix.status.status = RosNavSatStatus::kStatusFix;
  fix.status.service = RosNavSatStatus::kServiceGps;
  fix.latitude_deg = 39.95;
  fix.longitude_deg = -75.19;
  fix.altitude_m = 40.5;
  fix.position_covariance_m2 = {0.04, 0, 0, 0, 0.04, 0, 0, 0, 0.09};
  fix.position_covariance_type = RosNavSatFix::kCovarianceDiagonalKnown;
  out.push_back({RosType::kNavSatFix, testing::EncodeNavSatFix(fix, o)});
  RosRange range;
  range.header = Hdr(3);
  range.radiation_type = RosRange::kInfrared;
  range.field_of_view_rad = 0.05f;
  range.min_range_m = 0.2f;
  range.max_range_m = 100.f;
  range.range_m = 38.4f;
  out.push_back({RosType::kRange, testing::EncodeRange(range, o)});
  RosCompressedImage ci;
  ci.header = Hdr(4);
  ci.format = "bayer_rggb8; png compressed";
  ci.data = {pixels.data(), pixels.size()};
  out.push_back({RosType::kCompressedImage, testing::EncodeCompressedImage(ci, o)});
  RosImage im;
  im.header = Hdr(5);
  im.height = 2;
  im.width = 3;
  im.encoding = "rgb8";
  im.step = 10;  // one byte of row padding
  std::vector<uint8_t> rgb(20);
  for (size_t i = 0; i < rgb.size(); ++i) rgb[i] = uint8_t(i * 13);
  im.data = {rgb.data(), rgb.size()};
  out.push_back({RosType::kImage, testing::EncodeImage(im, o)});
  RosEventPacket p;
  p.header = Hdr(6);
  p.height = 720;
  p.width = 1280;
  p.seq = 7;
  p.encoding = "evt3";
  p.events = {evt3.data(), evt3.size()};
  out.push_back({RosType::kEventPacket, testing::EncodeEventPacket(p, o)});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: fuzz_make_seeds CORPUS_DIR\n");
    return 2;
  }
  const fs::path root = argv[1];
  for (const char* d : {"events_h5", "mcap", "ros2_messages"}) fs::create_directories(root / d);

  // HDF5 event files: the three compressions, small chunks, triggers.
  const std::vector<Event> events = SomeEvents(40, 64, 48);
  const std::vector<Trigger> triggers = {{900, 1, 0}, {1400, 0, 0}};
  struct H5Variant {
    const char* name;
    EventsH5WriterOptions::Compression compression;
    bool shuffle;
  };
  for (const H5Variant& v : {H5Variant{"gzip_shuffle.h5", EventsH5WriterOptions::Compression::kGzip, true},
                             H5Variant{"lzf.h5", EventsH5WriterOptions::Compression::kLzf, false},
                             H5Variant{"none.h5", EventsH5WriterOptions::Compression::kNone, false}}) {
    EventsH5WriterOptions o;
    o.chunk_events = 16;
    o.compression = v.compression;
    o.shuffle = v.shuffle;
    WriteEventsH5((root / "events_h5" / v.name).string(), events, {64, 48}, o, triggers);
  }
  // A whole M3ED recording: events, two 4x3 frames, IMU, calibration, GNSS, range.
  testing::M3edFileData m;
  m.events = SomeEvents(30, 16, 12);
  m.event_chunk = 16;
  for (int i = 0; i < 2; ++i) m.frames.push_back(cv::Mat(3, 4, CV_8UC3, cv::Scalar(10 * i, 50, 90)));
  m.frame_ts_us = {600, 1600};
  m.imu_ts_us = {500, 1000, 1500};
  m.imu_omega = {{0, 0, 0.1}, {0, 0.01, 0.1}, {0.02, 0, 0.1}};
  m.imu_accel = {{0, 0, 9.8}, {0, 0, 9.81}, {0.1, 0, 9.8}};
  testing::M3edCalibData calib;
  calib.camera.width = 16;
  calib.camera.height = 12;
  calib.camera.fx = calib.camera.fy = 20;
  calib.camera.cx = 7.5;
  calib.camera.cy = 5.5;
  m.event_calib = calib;
  calib.camera.width = 4;
  calib.camera.height = 3;
  m.frame_calib = calib;
  m.imu_T_to_prophesee_left = Eigen::Matrix4d::Identity();
  m.gnss_ts_us = {500, 1500};
  m.gnss_fix = {{39.95, -75.19, 40}, {39.9501, -75.19, 40.2}};
  m.gnss_h_acc = {0.02, 0.02};
  m.gnss_v_acc = {0.04, 0.04};
  m.range_ts_us = {700, 1700};
  m.range_m = {38.2, 38.4};
  testing::WriteM3edFile((root / "events_h5" / "m3ed_recording.h5").string(), m);

  // CDR messages: type byte (ros2_messages_fuzzer.cc) + message, LE, BE, XCDR2.
  std::vector<uint8_t> evt3;
  for (uint16_t w : EncodeEvt3(SomeEvents(12, 1280, 720), {{800, 1, 0}})) {
    evt3.push_back(uint8_t(w & 0xFF));
    evt3.push_back(uint8_t(w >> 8));
  }
  const std::vector<uint8_t> pixels = {0x89, 'P', 'N', 'G', 0, 1, 2, 3};
  // First byte = RosType - 1 (see ros2_messages_fuzzer.cc).
  const char* file_names[] = {"header", "imu", "navsatfix", "range", "compressed_image", "image", "event_packet"};
  struct CdrVariant {
    const char* name;
    testing::CdrWriterOptions o;
  };
  testing::CdrWriterOptions be, x2;
  be.big_endian = true;
  x2.xcdr2 = true;
  x2.pad_byte = 0xAA;
  for (const CdrVariant& v : {CdrVariant{"le", {}}, CdrVariant{"be", be}, CdrVariant{"xcdr2", x2}}) {
    for (const auto& [type, bytes] : Messages(v.o, evt3, pixels)) {
      const int k = static_cast<int>(type) - 1;
      WriteFile(root / "ros2_messages" / (std::string(file_names[k]) + "." + v.name), std::string(1, char(k)) + Str(bytes));
    }
  }

  // MCAP bags: chunked zstd / lz4 / uncompressed, unchunked, no summary.
  struct McapVariant {
    const char* name;
    bool chunked;
    const char* compression;
    bool summary;
  };
  for (const McapVariant& v : {McapVariant{"zstd.mcap", true, "zstd", true}, McapVariant{"lz4.mcap", true, "lz4", true},
                               McapVariant{"plain_chunks.mcap", true, "", true},
                               McapVariant{"unchunked.mcap", false, "", true},
                               McapVariant{"no_summary.mcap", true, "", false}}) {
    testing::McapWriterOptions o;
    o.chunked = v.chunked;
    o.compression = v.compression;
    o.summary = v.summary;
    o.chunk_target_bytes = 256;
    const std::string path = (root / "mcap" / v.name).string();
    {
      testing::McapWriter w(path, o);
      uint32_t seq = 0;
      std::map<RosType, uint16_t> channel;
      const char* topics[] = {"/event_camera/trigger", "/VN100T/imu", "/ublox/fix", "/sf000/range",
                              "/flir/image_raw/compressed", "/flir/image_raw", "/event_camera/events"};
      for (int round = 0; round < 2; ++round) {
        for (const auto& [type, bytes] : Messages({}, evt3, pixels)) {
          if (!channel.count(type)) {
            const uint16_t s = w.AddSchema(RosTypeName(type), "ros2msg", "");
            channel[type] = w.AddChannel(s, topics[static_cast<int>(type) - 1]);
          }
          w.AddMessage(channel[type], seq, 1700000000000000000ull + seq * 1000000ull,
                       1700000000000000000ull + seq * 1000000ull, Str(bytes));
          ++seq;
        }
      }
      w.AddMetadata("rosbag2", {{"serialized_metadata", ""}});
      w.Close();
    }
  }
  std::printf("seeds written to %s\n", root.string().c_str());
  return 0;
}
