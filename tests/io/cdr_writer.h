// Test-only CDR encoder mirroring io/ros2_messages.h (see the rules there),
// so tests can round-trip every decoded type. Header-only.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "io/ros2_messages.h"

namespace evortho::testing {

struct CdrWriterOptions {
  bool big_endian = false;  // encapsulation 00 00 instead of 00 01
  bool xcdr2 = false;       // PLAIN_CDR2 (00 07 / 00 06): max alignment 4
  // Value of padding bytes. Non-zero catches readers that read padding as
  // data and get lucky with zeros.
  uint8_t pad_byte = 0;
};

class CdrWriter {
 public:
  explicit CdrWriter(const CdrWriterOptions& options = {}) : options_(options) {
    const uint8_t kind =
        options.xcdr2 ? (options.big_endian ? 0x06 : 0x07) : (options.big_endian ? 0x00 : 0x01);
    bytes_ = {0x00, kind, 0x00, 0x00};
  }

  void Align(size_t n) {
    n = std::min<size_t>(n, options_.xcdr2 ? 4 : 8);
    while ((bytes_.size() - 4) % n != 0) bytes_.push_back(options_.pad_byte);
  }

  template <typename T>
  void Put(T value) {
    Align(sizeof(T));
    uint8_t b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    const uint16_t one = 1;
    const bool host_big = *reinterpret_cast<const uint8_t*>(&one) == 0;
    if (host_big != options_.big_endian) std::reverse(b, b + sizeof(T));
    bytes_.insert(bytes_.end(), b, b + sizeof(T));
  }

  void U8(uint8_t v) { Put(v); }
  void I8(int8_t v) { Put(v); }
  void Bool(bool v) { Put<uint8_t>(v ? 1 : 0); }
  void U16(uint16_t v) { Put(v); }
  void I32(int32_t v) { Put(v); }
  void U32(uint32_t v) { Put(v); }
  void U64(uint64_t v) { Put(v); }
  void F32(float v) { Put(v); }
  void F64(double v) { Put(v); }
  template <size_t N>
  void F64s(const std::array<double, N>& v) {
    for (double x : v) F64(x);
  }
  void String(const std::string& s) {
    U32(static_cast<uint32_t>(s.size() + 1));
    bytes_.insert(bytes_.end(), s.begin(), s.end());
    bytes_.push_back(0);
  }
  void Bytes(const uint8_t* data, size_t size) {
    U32(static_cast<uint32_t>(size));
    if (size > 0) bytes_.insert(bytes_.end(), data, data + size);
  }
  void Bytes(const RosBytesView& v) { Bytes(v.data, v.size); }
  void Bytes(const std::vector<uint8_t>& v) { Bytes(v.data(), v.size()); }

  void Header(const RosHeader& h) {
    I32(h.stamp.sec);
    U32(h.stamp.nanosec);
    String(h.frame_id);
  }

  const std::vector<uint8_t>& bytes() const { return bytes_; }

 private:
  CdrWriterOptions options_;
  std::vector<uint8_t> bytes_;
};

inline std::vector<uint8_t> EncodeHeader(const RosHeader& m, const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeImu(const RosImu& m, const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.F64s(m.orientation_xyzw);
  w.F64s(m.orientation_covariance);
  w.F64s(m.angular_velocity_rad_s);
  w.F64s(m.angular_velocity_covariance);
  w.F64s(m.linear_acceleration_m_s2);
  w.F64s(m.linear_acceleration_covariance);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeNavSatFix(const RosNavSatFix& m, const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.I8(m.status.status);
  w.U16(m.status.service);
  w.F64(m.latitude_deg);
  w.F64(m.longitude_deg);
  w.F64(m.altitude_m);
  w.F64s(m.position_covariance_m2);
  w.U8(m.position_covariance_type);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeRange(const RosRange& m, const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.U8(m.radiation_type);
  w.F32(m.field_of_view_rad);
  w.F32(m.min_range_m);
  w.F32(m.max_range_m);
  w.F32(m.range_m);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeCompressedImage(const RosCompressedImage& m,
                                                  const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.String(m.format);
  w.Bytes(m.data);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeImage(const RosImage& m, const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.U32(m.height);
  w.U32(m.width);
  w.String(m.encoding);
  w.U8(m.is_bigendian);
  w.U32(m.step);
  w.Bytes(m.data);
  return w.bytes();
}

inline std::vector<uint8_t> EncodeEventPacket(const RosEventPacket& m,
                                              const CdrWriterOptions& o = {}) {
  CdrWriter w(o);
  w.Header(m.header);
  w.U32(m.height);
  w.U32(m.width);
  w.U64(m.seq);
  w.U64(m.time_base);
  w.String(m.encoding);
  w.Bool(m.is_bigendian);
  w.Bytes(m.events);
  return w.bytes();
}

}  // namespace evortho::testing
