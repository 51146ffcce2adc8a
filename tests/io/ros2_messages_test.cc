#include "io/ros2_messages.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <random>

#include "core/error.h"
#include "io/ros2_image.h"
#include "tests/io/cdr_writer.h"

namespace evortho {
namespace {

using testing::CdrWriterOptions;
using Bytes = std::vector<uint8_t>;

// All three wire variants, with non-zero padding bytes.
std::vector<CdrWriterOptions> AllVariants() {
  std::vector<CdrWriterOptions> out;
  for (bool be : {false, true}) {
    for (bool x2 : {false, true}) {
      CdrWriterOptions o;
      o.big_endian = be;
      o.xcdr2 = x2;
      o.pad_byte = 0xEE;
      out.push_back(o);
    }
  }
  return out;
}

std::string VariantName(const CdrWriterOptions& o) {
  return std::string(o.big_endian ? "BE" : "LE") + (o.xcdr2 ? "/XCDR2" : "");
}

RosHeader MakeHeader(const std::string& frame_id) {
  RosHeader h;
  h.stamp.sec = 1700000123;
  h.stamp.nanosec = 987654321;
  h.frame_id = frame_id;
  return h;
}

// Expects fn() to throw evortho::Error whose what() contains `text`.
void ExpectError(const std::function<void()>& fn, const std::string& text) {
  try {
    fn();
    ADD_FAILURE() << "no exception, expected one containing: " << text;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << "message: " << e.what();
  }
}

// Bytes of a little-endian u32 / float, for hand-written messages.
void PutU32(Bytes* b, uint32_t v) {
  for (int i = 0; i < 4; ++i) b->push_back(uint8_t(v >> (8 * i)));
}

TEST(CdrHeader, HandWrittenLittleAndBigEndian) {
  // sec 1700000000 = 0x6553F100, nanosec 123456789 = 0x075BCD15, "imu".
  const Bytes le = {0x00, 0x01, 0x00, 0x00,  // encapsulation CDR_LE
                    0x00, 0xF1, 0x53, 0x65,  // sec
                    0x15, 0xCD, 0x5B, 0x07,  // nanosec
                    0x04, 0x00, 0x00, 0x00,  // length incl. NUL
                    'i',  'm',  'u',  0x00};
  const Bytes be = {0x00, 0x00, 0x00, 0x00, 0x65, 0x53, 0xF1, 0x00, 0x07, 0x5B,
                    0xCD, 0x15, 0x00, 0x00, 0x00, 0x04, 'i',  'm',  'u',  0x00};
  for (const Bytes& b : {le, be}) {
    const RosHeader h = DecodeHeader(b.data(), b.size());
    EXPECT_EQ(h.stamp.sec, 1700000000);
    EXPECT_EQ(h.stamp.nanosec, 123456789u);
    EXPECT_EQ(h.frame_id, "imu");
    EXPECT_EQ(h.stamp_ns(), 1700000000123456789LL);
    EXPECT_NEAR(h.stamp_s(), 1700000000.123456789, 1e-6);
  }
  EXPECT_EQ(testing::EncodeHeader(DecodeHeader(le.data(), le.size())), le);
  CdrWriterOptions o;
  o.big_endian = true;
  EXPECT_EQ(testing::EncodeHeader(DecodeHeader(be.data(), be.size()), o), be);
}

TEST(CdrHeader, RoundTripAndNegativeStamp) {
  for (const CdrWriterOptions& o : AllVariants()) {
    for (const std::string id : {"", "a", "ab", "abc", "abcd", "abcde"}) {
      RosHeader h = MakeHeader(id);
      h.stamp.sec = -3;
      const Bytes b = testing::EncodeHeader(h, o);
      const RosHeader d = DecodeHeader(b.data(), b.size());
      EXPECT_EQ(d.stamp.sec, -3) << VariantName(o);
      EXPECT_EQ(d.stamp.nanosec, h.stamp.nanosec);
      EXPECT_EQ(d.frame_id, id);
      EXPECT_EQ(d.stamp_ns(), -3LL * 1000000000 + 987654321);
    }
  }
}

TEST(CdrHeader, ZeroLengthStringIsEmpty) {
  Bytes b = {0x00, 0x01, 0x00, 0x00};
  PutU32(&b, 5);
  PutU32(&b, 6);
  PutU32(&b, 0);  // some writers emit 0 for ""
  const RosHeader h = DecodeHeader(b.data(), b.size());
  EXPECT_EQ(h.frame_id, "");
  EXPECT_EQ(h.stamp.sec, 5);
}

TEST(CdrRange, HandWritten) {
  // frame_id "abcd" (5 bytes with NUL) leaves the origin at 17: uint8 at 17,
  // then 2 padding bytes so the floats start at 20.
  Bytes b = {0x00, 0x01, 0x00, 0x00};
  PutU32(&b, 1);  // sec
  PutU32(&b, 2);  // nanosec
  PutU32(&b, 5);
  for (char c : std::string("abcd")) b.push_back(uint8_t(c));
  b.push_back(0);
  b.push_back(1);  // radiation_type INFRARED at origin 17
  b.push_back(0);  // padding
  b.push_back(0);
  const Bytes floats = {0x00, 0x00, 0x00, 0x3F,   // 0.5
                        0x00, 0x00, 0x80, 0x3E,   // 0.25
                        0x00, 0x00, 0xC8, 0x42,   // 100
                        0x00, 0x00, 0x16, 0x42};  // 37.5
  b.insert(b.end(), floats.begin(), floats.end());
  ASSERT_EQ(b.size(), 40u);
  const RosRange r = DecodeRange(b.data(), b.size());
  EXPECT_EQ(r.header.stamp.sec, 1);
  EXPECT_EQ(r.header.stamp.nanosec, 2u);
  EXPECT_EQ(r.header.frame_id, "abcd");
  EXPECT_EQ(r.radiation_type, RosRange::kInfrared);
  EXPECT_EQ(r.field_of_view_rad, 0.5f);
  EXPECT_EQ(r.min_range_m, 0.25f);
  EXPECT_EQ(r.max_range_m, 100.0f);
  EXPECT_EQ(r.range_m, 37.5f);
  EXPECT_EQ(testing::EncodeRange(r), b);
}

TEST(CdrRange, RoundTrip) {
  for (const CdrWriterOptions& o : AllVariants()) {
    for (const std::string id : {"sf000", "sf00", "s"}) {
      RosRange r;
      r.header = MakeHeader(id);
      r.radiation_type = RosRange::kInfrared;
      r.field_of_view_rad = 0.0349f;
      r.min_range_m = 0.2f;
      r.max_range_m = 130.f;
      r.range_m = std::numeric_limits<float>::infinity();
      const Bytes b = testing::EncodeRange(r, o);
      const RosRange d = DecodeRange(b.data(), b.size());
      EXPECT_EQ(d.header.frame_id, id) << VariantName(o);
      EXPECT_EQ(d.radiation_type, r.radiation_type);
      EXPECT_EQ(d.field_of_view_rad, r.field_of_view_rad);
      EXPECT_EQ(d.min_range_m, r.min_range_m);
      EXPECT_EQ(d.max_range_m, r.max_range_m);
      EXPECT_EQ(d.range_m, r.range_m);
    }
  }
}

// Hand-written EventPacket: the uint64 seq sits at origin 32 (buffer 36), so
// a reader that aligned from the buffer start would read it at buffer 32.
TEST(CdrEventPacket, HandWrittenAlignsFromOrigin) {
  Bytes b = {0x00, 0x01, 0x00, 0x00};
  PutU32(&b, 10);
  PutU32(&b, 20);
  PutU32(&b, 6);
  for (char c : std::string("event")) b.push_back(uint8_t(c));
  b.push_back(0);  // origin 18
  b.push_back(0);  // padding to 20
  b.push_back(0);
  PutU32(&b, 720);   // height @20
  PutU32(&b, 1280);  // width @24
  PutU32(&b, 0);     // padding to 32
  PutU32(&b, 7);     // seq @32 (low word)
  PutU32(&b, 0);
  const Bytes tb = {0x08, 0x07, 0x06, 0x05, 0x04, 0x03, 0x02, 0x01};
  b.insert(b.end(), tb.begin(), tb.end());  // time_base @40
  PutU32(&b, 5);                            // encoding @48
  for (char c : std::string("evt3")) b.push_back(uint8_t(c));
  b.push_back(0);  // origin 57
  b.push_back(0);  // is_bigendian @57
  b.push_back(0);  // padding to 60
  b.push_back(0);
  PutU32(&b, 4);  // events count @60
  for (uint8_t v : {0xAA, 0xBB, 0xCC, 0xDD}) b.push_back(v);
  ASSERT_EQ(b.size(), 72u);

  const RosEventPacket p = DecodeEventPacket(b.data(), b.size());
  EXPECT_EQ(p.header.stamp.sec, 10);
  EXPECT_EQ(p.header.stamp.nanosec, 20u);
  EXPECT_EQ(p.header.frame_id, "event");
  EXPECT_EQ(p.height, 720u);
  EXPECT_EQ(p.width, 1280u);
  EXPECT_EQ(p.seq, 7u);
  EXPECT_EQ(p.time_base, 0x0102030405060708ull);
  EXPECT_EQ(p.encoding, "evt3");
  EXPECT_FALSE(p.is_bigendian);
  ASSERT_EQ(p.events.size, 4u);
  EXPECT_EQ(p.events.data, b.data() + 68);  // a view, not a copy
  EXPECT_EQ(p.events.data[3], 0xDD);
  EXPECT_EQ(testing::EncodeEventPacket(p), b);
}

RosEventPacket MakeEventPacket(const std::string& frame_id, const Bytes& events) {
  RosEventPacket p;
  p.header = MakeHeader(frame_id);
  p.height = 720;
  p.width = 1280;
  p.seq = 123456789012345ull;
  p.time_base = 0xFFFFFFFFFFFFFFF0ull;
  p.encoding = "evt3";
  p.is_bigendian = true;
  p.events = {events.data(), events.size()};
  return p;
}

TEST(CdrEventPacket, RoundTripIsAView) {
  Bytes events(1001);
  for (size_t i = 0; i < events.size(); ++i) events[i] = uint8_t(i * 7);
  for (const CdrWriterOptions& o : AllVariants()) {
    for (const std::string id : {"", "x", "event_camera", "evcam"}) {
      const Bytes b = testing::EncodeEventPacket(MakeEventPacket(id, events), o);
      const RosEventPacket d = DecodeEventPacket(b.data(), b.size());
      EXPECT_EQ(d.header.frame_id, id) << VariantName(o);
      EXPECT_EQ(d.header.stamp.sec, 1700000123);
      EXPECT_EQ(d.height, 720u);
      EXPECT_EQ(d.width, 1280u);
      EXPECT_EQ(d.seq, 123456789012345ull);
      EXPECT_EQ(d.time_base, 0xFFFFFFFFFFFFFFF0ull);
      EXPECT_EQ(d.encoding, "evt3");
      EXPECT_TRUE(d.is_bigendian);
      ASSERT_EQ(d.events.size, events.size());
      EXPECT_EQ(d.events.data + d.events.size, b.data() + b.size());
      EXPECT_EQ(0, std::memcmp(d.events.data, events.data(), events.size()));
    }
  }
  // Empty packet.
  const Bytes b = testing::EncodeEventPacket(MakeEventPacket("e", {}));
  EXPECT_EQ(DecodeEventPacket(b.data(), b.size()).events.size, 0u);
}

RosImu MakeImu(const std::string& frame_id) {
  RosImu m;
  m.header = MakeHeader(frame_id);
  m.orientation_xyzw = {0.1, -0.2, 0.3, 0.9273618495495704};
  m.angular_velocity_rad_s = {0.01, -0.02, 0.4};
  m.linear_acceleration_m_s2 = {0.1, 0.2, -9.81};
  for (int i = 0; i < 9; ++i) {
    m.orientation_covariance[i] = 1e-4 * (i + 1);
    m.angular_velocity_covariance[i] = -1e-6 * (i + 2);
    m.linear_acceleration_covariance[i] = 3.5 + i;
  }
  return m;
}

TEST(CdrImu, RoundTripEveryPadding) {
  for (const CdrWriterOptions& o : AllVariants()) {
    // Frame ids of 0..8 chars cover every padding before the doubles.
    for (int len = 0; len <= 8; ++len) {
      const RosImu m = MakeImu(std::string(len, 'f'));
      const Bytes b = testing::EncodeImu(m, o);
      const RosImu d = DecodeImu(b.data(), b.size());
      EXPECT_EQ(d.header.frame_id, m.header.frame_id) << VariantName(o);
      EXPECT_EQ(d.header.stamp.ns(), m.header.stamp.ns());
      EXPECT_EQ(d.orientation_xyzw, m.orientation_xyzw);
      EXPECT_EQ(d.orientation_covariance, m.orientation_covariance);
      EXPECT_EQ(d.angular_velocity_rad_s, m.angular_velocity_rad_s);
      EXPECT_EQ(d.angular_velocity_covariance, m.angular_velocity_covariance);
      EXPECT_EQ(d.linear_acceleration_m_s2, m.linear_acceleration_m_s2);
      EXPECT_EQ(d.linear_acceleration_covariance, m.linear_acceleration_covariance);
      // The leading header of any message decodes on its own.
      EXPECT_EQ(DecodeHeader(b.data(), b.size(), "sensor_msgs/msg/Imu").frame_id,
                m.header.frame_id);
    }
  }
}

TEST(CdrImu, XcdrPaddingDiffers) {
  // "abc" leaves the origin at 16 -> no padding either way; "abcde" leaves
  // it at 18: XCDR1 pads to 24, PLAIN_CDR2 only to 20.
  CdrWriterOptions x2;
  x2.xcdr2 = true;
  const RosImu m = MakeImu("abcde");
  EXPECT_EQ(testing::EncodeImu(m).size(), testing::EncodeImu(m, x2).size() + 4);
}

TEST(CdrImu, TruncatedAtEveryLengthThrows) {
  const Bytes full = testing::EncodeImu(MakeImu("imu_link"));
  for (size_t n = 0; n < full.size(); ++n) {
    // A fresh allocation of exactly n bytes so ASan sees any overread.
    const Bytes cut(full.begin(), full.begin() + n);
    EXPECT_THROW(DecodeImu(cut.data(), cut.size()), Error) << n;
  }
  EXPECT_NO_THROW(DecodeImu(full.data(), full.size()));
}

TEST(CdrImu, ErrorNamesTypeAndField) {
  // "imu" -> header ends at origin 16; orientation 16..48, covariance
  // 48..120, angular_velocity 120..144 (buffer 124..148).
  const Bytes full = testing::EncodeImu(MakeImu("imu"));
  const Bytes cut(full.begin(), full.begin() + 140);
  ExpectError([&] { DecodeImu(cut.data(), cut.size()); },
              "sensor_msgs/msg/Imu.angular_velocity: needs 24 byte(s) at "
              "byte 124, message ends at byte 140");
  try {
    DecodeImu(cut.data(), cut.size());
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "sensor_msgs/msg/Imu.angular_velocity");
    EXPECT_EQ(e.file(), "");
  }
}

TEST(CdrEventPacket, TruncatedAtEveryLengthThrows) {
  const Bytes events(37, 0x5A);
  const Bytes full = testing::EncodeEventPacket(MakeEventPacket("event_cam", events));
  for (size_t n = 0; n < full.size(); ++n) {
    const Bytes cut(full.begin(), full.begin() + n);
    EXPECT_THROW(DecodeEventPacket(cut.data(), cut.size()), Error) << n;
  }
  const Bytes cut(full.begin(), full.end() - 1);
  ExpectError([&] { DecodeEventPacket(cut.data(), cut.size()); },
              "event_camera_msgs/msg/EventPacket.events: sequence count 37");
}

TEST(CdrNavSatFix, RoundTripAndAccuracy) {
  for (const CdrWriterOptions& o : AllVariants()) {
    RosNavSatFix m;
    m.header = MakeHeader("gps");  // status int8 at 16, uint16 at 18
    m.status.status = RosNavSatStatus::kStatusGbasFix;
    m.status.service = RosNavSatStatus::kServiceGps | RosNavSatStatus::kServiceGalileo;
    m.latitude_deg = 39.9522188;
    m.longitude_deg = -75.1932137;
    m.altitude_m = 12.25;
    m.position_covariance_m2 = {0.04, 0.001, 0, 0.001, 0.0625, 0, 0, 0, 0.36};
    m.position_covariance_type = RosNavSatFix::kCovarianceDiagonalKnown;
    const Bytes b = testing::EncodeNavSatFix(m, o);
    const RosNavSatFix d = DecodeNavSatFix(b.data(), b.size());
    EXPECT_EQ(d.header.frame_id, "gps") << VariantName(o);
    EXPECT_EQ(d.status.status, RosNavSatStatus::kStatusGbasFix);
    EXPECT_EQ(d.status.service, 9);
    EXPECT_EQ(d.latitude_deg, m.latitude_deg);
    EXPECT_EQ(d.longitude_deg, m.longitude_deg);
    EXPECT_EQ(d.altitude_m, m.altitude_m);
    EXPECT_EQ(d.position_covariance_m2, m.position_covariance_m2);
    EXPECT_EQ(d.position_covariance_type, m.position_covariance_type);
    EXPECT_TRUE(d.has_fix());
    EXPECT_NEAR(d.h_acc_m(), std::sqrt((0.04 + 0.0625) / 2), 1e-12);
    EXPECT_NEAR(d.v_acc_m(), 0.6, 1e-12);
  }
  RosNavSatFix unknown;
  unknown.position_covariance_m2 = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  unknown.position_covariance_type = RosNavSatFix::kCovarianceUnknown;
  unknown.status.status = RosNavSatStatus::kStatusNoFix;
  const Bytes b = testing::EncodeNavSatFix(unknown);
  const RosNavSatFix d = DecodeNavSatFix(b.data(), b.size());
  EXPECT_TRUE(std::isnan(d.h_acc_m()));
  EXPECT_TRUE(std::isnan(d.v_acc_m()));
  EXPECT_FALSE(d.has_fix());
}

TEST(CdrCompressedImage, RoundTripIsAView) {
  const Bytes png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n', 1, 2, 3};
  for (const CdrWriterOptions& o : AllVariants()) {
    RosCompressedImage m;
    m.header = MakeHeader("flir");
    m.format = "bayer_rggb8; png compressed";
    m.data = {png.data(), png.size()};
    const Bytes b = testing::EncodeCompressedImage(m, o);
    const RosCompressedImage d = DecodeCompressedImage(b.data(), b.size());
    EXPECT_EQ(d.header.frame_id, "flir") << VariantName(o);
    EXPECT_EQ(d.format, m.format);
    ASSERT_EQ(d.data.size, png.size());
    EXPECT_GE(d.data.data, b.data());
    EXPECT_EQ(0, std::memcmp(d.data.data, png.data(), png.size()));
  }
}

TEST(CdrImage, RoundTrip) {
  const Bytes pixels = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12};
  for (const CdrWriterOptions& o : AllVariants()) {
    RosImage m;
    m.header = MakeHeader("cam0");
    m.height = 2;
    m.width = 2;
    m.encoding = "rgb8";  // 5 bytes: is_bigendian at origin 29, step at 32
    m.is_bigendian = 1;
    m.step = 6;
    m.data = {pixels.data(), pixels.size()};
    const Bytes b = testing::EncodeImage(m, o);
    const RosImage d = DecodeImage(b.data(), b.size());
    EXPECT_EQ(d.header.frame_id, "cam0") << VariantName(o);
    EXPECT_EQ(d.height, 2u);
    EXPECT_EQ(d.width, 2u);
    EXPECT_EQ(d.encoding, "rgb8");
    EXPECT_EQ(d.is_bigendian, 1);
    EXPECT_EQ(d.step, 6u);
    ASSERT_EQ(d.data.size, pixels.size());
    EXPECT_EQ(0, std::memcmp(d.data.data, pixels.data(), pixels.size()));
  }
}

TEST(CdrReader, BadEncapsulation) {
  Bytes ok = testing::EncodeHeader(MakeHeader("x"));
  ExpectError([&] { DecodeHeader(ok.data(), 3); },
              "std_msgs/msg/Header.encapsulation: message has 3 bytes");
  ExpectError([&] { DecodeHeader(nullptr, 0); }, "encapsulation");
  for (uint8_t kind : {0x02, 0x03, 0x08, 0x09, 0x0a, 0x0b, 0x42}) {
    Bytes b = ok;
    b[1] = kind;
    ExpectError([&] { DecodeImu(b.data(), b.size()); },
                "sensor_msgs/msg/Imu.encapsulation: unsupported CDR "
                "encapsulation");
  }
  Bytes b = ok;
  b[0] = 0x01;  // byte 0 must be 0
  ExpectError([&] { DecodeHeader(b.data(), b.size()); }, "01 01");
  b = ok;
  b[2] = 0x00;
  b[3] = 0x03;  // options are ignored (padding count in some writers)
  EXPECT_EQ(DecodeHeader(b.data(), b.size()).frame_id, "x");
}

TEST(CdrReader, BadStringsAndCounts) {
  Bytes b = testing::EncodeHeader(MakeHeader("frame"));
  b.back() = 'X';  // NUL replaced
  ExpectError([&] { DecodeHeader(b.data(), b.size()); },
              "std_msgs/msg/Header.frame_id: string of 6 byte(s)");
  ExpectError([&] { DecodeHeader(b.data(), b.size()); }, "no terminating NUL");
  b = testing::EncodeHeader(MakeHeader("frame"));
  b[12] = 0xFF;  // string length 0x00FFFFFF
  b[13] = 0xFF;
  b[14] = 0xFF;
  ExpectError([&] { DecodeHeader(b.data(), b.size()); }, "exceeds the 6 byte(s) left");

  const Bytes events(8, 1);
  Bytes p = testing::EncodeEventPacket(MakeEventPacket("e", events));
  // Count sits 8 + 4 bytes before the end; make it huge.
  const size_t at = p.size() - events.size() - 4;
  p[at + 3] = 0x7F;
  ExpectError([&] { DecodeEventPacket(p.data(), p.size()); },
              "event_camera_msgs/msg/EventPacket.events: sequence count");
  CdrReader r(p.data(), p.size(), "t");
  ExpectError([&] { r.SequenceCount(8, "x"); }, "only");
}

TEST(CdrReader, RandomGarbageNeverCrashes) {
  std::mt19937 rng(42);
  const std::vector<std::function<void(const Bytes&)>> decoders = {
      [](const Bytes& b) { DecodeHeader(b.data(), b.size()); },
      [](const Bytes& b) { DecodeImu(b.data(), b.size()); },
      [](const Bytes& b) { DecodeNavSatFix(b.data(), b.size()); },
      [](const Bytes& b) { DecodeRange(b.data(), b.size()); },
      [](const Bytes& b) { DecodeCompressedImage(b.data(), b.size()); },
      [](const Bytes& b) { DecodeImage(b.data(), b.size()); },
      [](const Bytes& b) { DecodeEventPacket(b.data(), b.size()); },
  };
  const Bytes events(50, 3);
  const Bytes valid = testing::EncodeEventPacket(MakeEventPacket("event_cam", events));
  int errors = 0, decoded = 0;
  for (int iter = 0; iter < 3000; ++iter) {
    Bytes b;
    if (iter % 2 == 0) {  // random bytes with a valid encapsulation
      b.resize(rng() % 200);
      for (uint8_t& v : b) v = uint8_t(rng());
      if (b.size() >= 2) {
        b[0] = 0;
        b[1] = uint8_t(rng() % 2);
      }
    } else {  // a valid message with a few bytes flipped
      b = valid;
      for (int k = 0; k < 3; ++k) b[4 + rng() % (b.size() - 4)] = uint8_t(rng());
    }
    for (const auto& decode : decoders) {
      try {
        decode(b);
        ++decoded;
      } catch (const Error&) {
        ++errors;
      }
    }
  }
  EXPECT_GT(errors, 0);
  EXPECT_GT(decoded, 0);
}

TEST(RosTypes, Table) {
  for (const std::string& name : SupportedRosTypes()) {
    EXPECT_TRUE(IsSupportedRosType(name));
    EXPECT_EQ(RosTypeName(RosTypeFromName(name)), name);
  }
  EXPECT_EQ(SupportedRosTypes().size(), 7u);
  EXPECT_EQ(RosTypeFromName("event_camera_msgs/msg/EventPacket"), RosType::kEventPacket);
  EXPECT_EQ(RosTypeFromName("sensor_msgs/msg/Imu"), RosType::kImu);
  EXPECT_FALSE(IsSupportedRosType("sensor_msgs/Imu"));  // ROS 1 spelling
  EXPECT_FALSE(IsSupportedRosType("flir_camera_msgs/msg/ImageMetaData"));
  EXPECT_STREQ(RosTypeName(RosType::kUnknown), "");
}

// ---------------------------------------------------------------------------
// RosImageToMat

// An Image whose data lives in `storage`.
RosImage MakeImage(const std::string& encoding, uint32_t w, uint32_t h, uint32_t step,
                   const Bytes& storage, uint8_t big = 0) {
  RosImage m;
  m.encoding = encoding;
  m.width = w;
  m.height = h;
  m.step = step;
  m.is_bigendian = big;
  m.data = {storage.data(), storage.size()};
  return m;
}

TEST(RosImageToMat, Mono8WithRowPadding) {
  // 3x2, step 5: two padding bytes per row (0xEE must not show up).
  const Bytes d = {1, 2, 3, 0xEE, 0xEE, 4, 5, 6, 0xEE, 0xEE};
  std::string pattern = "junk";
  const cv::Mat m = RosImageToMat(MakeImage("mono8", 3, 2, 5, d), &pattern);
  ASSERT_EQ(m.type(), CV_8UC1);
  ASSERT_EQ(m.size(), cv::Size(3, 2));
  EXPECT_EQ(pattern, "");
  EXPECT_EQ(m.at<uint8_t>(0, 2), 3);
  EXPECT_EQ(m.at<uint8_t>(1, 0), 4);
  EXPECT_EQ(m.at<uint8_t>(1, 2), 6);
  EXPECT_NE(static_cast<const void*>(m.data), d.data());  // owned copy
  // The last row may omit its padding.
  const Bytes short_last = {1, 2, 3, 0xEE, 0xEE, 4, 5, 6};
  EXPECT_EQ(RosImageToMat(MakeImage("mono8", 3, 2, 5, short_last)).at<uint8_t>(1, 2), 6);
}

TEST(RosImageToMat, Mono16BothEndians) {
  // 2x1 values 0x0102, 0xA0B0 with 2 padding bytes.
  const Bytes le = {0x02, 0x01, 0xB0, 0xA0, 0xEE, 0xEE};
  const Bytes be = {0x01, 0x02, 0xA0, 0xB0, 0xEE, 0xEE};
  for (const std::string enc : {"mono16", "16UC1"}) {
    const cv::Mat a = RosImageToMat(MakeImage(enc, 2, 1, 6, le, 0));
    const cv::Mat b = RosImageToMat(MakeImage(enc, 2, 1, 6, be, 1));
    ASSERT_EQ(a.type(), CV_16UC1);
    ASSERT_EQ(b.type(), CV_16UC1);
    EXPECT_EQ(a.at<uint16_t>(0, 0), 0x0102);
    EXPECT_EQ(a.at<uint16_t>(0, 1), 0xA0B0);
    EXPECT_EQ(b.at<uint16_t>(0, 0), 0x0102);
    EXPECT_EQ(b.at<uint16_t>(0, 1), 0xA0B0);
  }
}

TEST(RosImageToMat, Colour8) {
  // One row, 2 pixels: (R,G,B) = (10,20,30), (40,50,60), step padded to 8.
  const Bytes rgb = {10, 20, 30, 40, 50, 60, 0xEE, 0xEE};
  const Bytes bgr = {30, 20, 10, 60, 50, 40, 0xEE, 0xEE};
  for (const auto& [enc, bytes] :
       std::vector<std::pair<std::string, Bytes>>{{"rgb8", rgb}, {"bgr8", bgr}}) {
    const cv::Mat m = RosImageToMat(MakeImage(enc, 2, 1, 8, bytes));
    ASSERT_EQ(m.type(), CV_8UC3) << enc;
    EXPECT_EQ(m.at<cv::Vec3b>(0, 0), cv::Vec3b(30, 20, 10)) << enc;
    EXPECT_EQ(m.at<cv::Vec3b>(0, 1), cv::Vec3b(60, 50, 40)) << enc;
  }
  const Bytes rgba = {10, 20, 30, 255, 40, 50, 60, 128, 0xEE};
  const Bytes bgra = {30, 20, 10, 255, 60, 50, 40, 128, 0xEE};
  for (const auto& [enc, bytes] :
       std::vector<std::pair<std::string, Bytes>>{{"rgba8", rgba}, {"bgra8", bgra}}) {
    const cv::Mat m = RosImageToMat(MakeImage(enc, 2, 1, 9, bytes));
    ASSERT_EQ(m.type(), CV_8UC4) << enc;
    EXPECT_EQ(m.at<cv::Vec4b>(0, 0), cv::Vec4b(30, 20, 10, 255)) << enc;
    EXPECT_EQ(m.at<cv::Vec4b>(0, 1), cv::Vec4b(60, 50, 40, 128)) << enc;
  }
}

TEST(RosImageToMat, Colour16BigEndianAndPadding) {
  // 1 pixel per row, 2 rows, step 8 (2 bytes padding): rgb16 big-endian.
  const Bytes be = {0x01, 0x00, 0x02, 0x00, 0x03, 0x00, 0xEE, 0xEE,
                    0xFF, 0xFE, 0x00, 0x01, 0x80, 0x00, 0xEE, 0xEE};
  const cv::Mat m = RosImageToMat(MakeImage("rgb16", 1, 2, 8, be, 1));
  ASSERT_EQ(m.type(), CV_16UC3);
  EXPECT_EQ(m.at<cv::Vec3w>(0, 0), cv::Vec3w(0x0300, 0x0200, 0x0100));
  EXPECT_EQ(m.at<cv::Vec3w>(1, 0), cv::Vec3w(0x8000, 0x0001, 0xFFFE));
  const cv::Mat b = RosImageToMat(MakeImage("bgr16", 1, 2, 8, be, 1));
  EXPECT_EQ(b.at<cv::Vec3w>(0, 0), cv::Vec3w(0x0100, 0x0200, 0x0300));
  const cv::Mat le = RosImageToMat(MakeImage("bgr16", 1, 2, 8, be, 0));
  EXPECT_EQ(le.at<cv::Vec3w>(0, 0), cv::Vec3w(0x0001, 0x0002, 0x0003));
  const Bytes rgba = {0, 1, 0, 2, 0, 3, 0, 4};
  const cv::Mat a = RosImageToMat(MakeImage("rgba16", 1, 1, 8, rgba, 1));
  ASSERT_EQ(a.type(), CV_16UC4);
  EXPECT_EQ(a.at<cv::Vec4w>(0, 0), cv::Vec4w(3, 2, 1, 4));
}

TEST(RosImageToMat, BayerIsRawMosaicWithPattern) {
  const Bytes d8 = {1, 2, 3, 4, 0xEE, 5, 6, 7, 8, 0xEE};
  const Bytes d16 = {0, 1, 0, 2, 0xEE, 0xEE, 0, 3, 0, 4, 0xEE, 0xEE};
  for (const std::string p : {"rggb", "bggr", "gbrg", "grbg"}) {
    std::string pattern;
    const cv::Mat m8 = RosImageToMat(MakeImage("bayer_" + p + "8", 4, 2, 5, d8), &pattern);
    EXPECT_EQ(pattern, p);
    ASSERT_EQ(m8.type(), CV_8UC1);
    EXPECT_EQ(m8.at<uint8_t>(1, 3), 8);
    pattern.clear();
    const cv::Mat m16 = RosImageToMat(MakeImage("bayer_" + p + "16", 2, 2, 6, d16, 1), &pattern);
    EXPECT_EQ(pattern, p);
    ASSERT_EQ(m16.type(), CV_16UC1);
    EXPECT_EQ(m16.at<uint16_t>(1, 1), 4);
  }
}

TEST(RosImageToMat, Errors) {
  const Bytes d(16, 0);
  ExpectError([&] { RosImageToMat(MakeImage("yuv422", 2, 2, 4, d)); },
              "sensor_msgs/msg/Image.encoding: unsupported image encoding "
              "'yuv422'");
  ExpectError([&] { RosImageToMat(MakeImage("rgb8", 2, 2, 5, d)); },
              "sensor_msgs/msg/Image.step: step 5 < width 2");
  ExpectError([&] { RosImageToMat(MakeImage("mono8", 4, 5, 4, d)); },
              "sensor_msgs/msg/Image.data: has 16 bytes");
  ExpectError([&] { RosImageToMat(MakeImage("mono8", 4, 0xFFFFFFF, 0xFFFFFFFF, d)); },
              "sensor_msgs/msg/Image.data");
  EXPECT_TRUE(RosImageToMat(MakeImage("mono8", 0, 0, 0, {})).empty());
}

TEST(RosImageToMat, DecodedMessage) {
  // Full path: CDR Image -> decode -> Mat.
  const Bytes pixels = {10, 20, 30, 40, 50, 60, 0, 0};
  RosImage m = MakeImage("rgb8", 2, 1, 8, pixels);
  m.header = MakeHeader("cam");
  const Bytes b = testing::EncodeImage(m);
  const cv::Mat mat = RosImageToMat(DecodeImage(b.data(), b.size()));
  EXPECT_EQ(mat.at<cv::Vec3b>(0, 1), cv::Vec3b(60, 50, 40));
}

}  // namespace
}  // namespace evortho
