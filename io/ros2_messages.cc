#include "io/ros2_messages.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>

#include "core/error.h"

namespace evortho {
namespace {

// Encapsulation kinds (DDS-XTypes 1.3 §7.6.3.1.2, Table 60).
constexpr uint8_t kCdrBe = 0x00, kCdrLe = 0x01, kPlCdrBe = 0x02, kPlCdrLe = 0x03, kCdr2Be = 0x06,
                  kCdr2Le = 0x07, kDCdr2Be = 0x08, kDCdr2Le = 0x09, kPlCdr2Be = 0x0a,
                  kPlCdr2Le = 0x0b;

bool HostIsBigEndian() {
  const uint16_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

template <typename T>
T Load(const uint8_t* p, bool swap) {
  uint8_t bytes[sizeof(T)];
  std::memcpy(bytes, p, sizeof(T));
  if (swap) {
    for (size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(bytes[i], bytes[sizeof(T) - 1 - i]);
  }
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return value;
}

std::string KindName(uint8_t kind) {
  switch (kind) {
    case kPlCdrBe:
      return "PL_CDR_BE";
    case kPlCdrLe:
      return "PL_CDR_LE";
    case kDCdr2Be:
      return "DELIMITED_CDR2_BE";
    case kDCdr2Le:
      return "DELIMITED_CDR2_LE";
    case kPlCdr2Be:
      return "PL_CDR2_BE";
    case kPlCdr2Le:
      return "PL_CDR2_LE";
    default:
      return "unknown";
  }
}

std::string Hex2(uint8_t a, uint8_t b) {
  char buf[8];
  std::snprintf(buf, sizeof(buf), "%02x %02x", a, b);
  return buf;
}

}  // namespace

CdrReader::CdrReader(const uint8_t* data, size_t size, const char* type) : type_(type) {
  if (data == nullptr) Fail("encapsulation", "no message data");
  if (size < kHeaderSize) {
    Fail("encapsulation", "message has " + std::to_string(size) +
                              " bytes, shorter than the 4-byte CDR "
                              "encapsulation header");
  }
  const uint8_t kind = data[1];
  bool little = false;
  if (data[0] == 0 && (kind == kCdrLe || kind == kCdrBe)) {
    little = kind == kCdrLe;
  } else if (data[0] == 0 && (kind == kCdr2Le || kind == kCdr2Be)) {
    // PLAIN_CDR2: final structs as in XCDR1, but 8-byte types align to 4.
    little = kind == kCdr2Le;
    max_align_ = 4;
  } else {
    Fail("encapsulation", "unsupported CDR encapsulation " + Hex2(data[0], kind) + " (" +
                              KindName(kind) +
                              "); expected 00 01 (CDR little-endian) or 00 00 (big-endian)");
  }
  big_endian_ = !little;
  data_ = data + kHeaderSize;
  size_ = size - kHeaderSize;
}

void CdrReader::Fail(const char* field, const std::string& message) const {
  throw Error(message, "", std::string(type_) + "." + field);
}

const uint8_t* CdrReader::Take(size_t n, size_t align, const char* field) {
  align = std::min(align, max_align_);
  size_t start = pos_;
  if (align > 1) start = (pos_ + align - 1) / align * align;
  // start <= size_ check first so the subtraction cannot wrap.
  if (start > size_ || n > size_ - start) {
    Fail(field, "needs " + std::to_string(n) + " byte(s) at byte " +
                    std::to_string(kHeaderSize + start) + ", message ends at byte " +
                    std::to_string(kHeaderSize + size_));
  }
  pos_ = start + n;
  return data_ + start;
}

uint8_t CdrReader::U8(const char* field) { return *Take(1, 1, field); }

uint16_t CdrReader::U16(const char* field) {
  return Load<uint16_t>(Take(2, 2, field), big_endian_ != HostIsBigEndian());
}

uint32_t CdrReader::U32(const char* field) {
  return Load<uint32_t>(Take(4, 4, field), big_endian_ != HostIsBigEndian());
}

uint64_t CdrReader::U64(const char* field) {
  return Load<uint64_t>(Take(8, 8, field), big_endian_ != HostIsBigEndian());
}

float CdrReader::F32(const char* field) {
  return Load<float>(Take(4, 4, field), big_endian_ != HostIsBigEndian());
}

double CdrReader::F64(const char* field) {
  return Load<double>(Take(8, 8, field), big_endian_ != HostIsBigEndian());
}

void CdrReader::F64s(double* out, size_t n, const char* field) {
  if (n == 0) return;
  // One bounds check for the whole run: elements after the first need no
  // padding since 8 is a multiple of every max alignment.
  if (n > remaining() / 8 + 1) {  // also keeps 8 * n from overflowing
    Fail(field, std::to_string(n) + " float64 at byte " + std::to_string(offset()) +
                    " exceed the " + std::to_string(remaining()) + " byte(s) left");
  }
  const uint8_t* p = Take(8 * n, 8, field);
  const bool swap = big_endian_ != HostIsBigEndian();
  for (size_t i = 0; i < n; ++i) out[i] = Load<double>(p + 8 * i, swap);
}

std::string CdrReader::String(const char* field) {
  const uint32_t length = U32(field);
  // Length 0 is not valid CDR but some writers emit it for "": accept it.
  if (length == 0) return std::string();
  if (length > remaining()) {
    Fail(field, "string length " + std::to_string(length) + " at byte " +
                    std::to_string(offset() - 4) + " exceeds the " + std::to_string(remaining()) +
                    " byte(s) left");
  }
  const char* p = reinterpret_cast<const char*>(Take(length, 1, field));
  if (p[length - 1] != '\0') {
    Fail(field, "string of " + std::to_string(length) + " byte(s) ending at byte " +
                    std::to_string(offset()) + " has no terminating NUL");
  }
  return std::string(p, length - 1);
}

uint32_t CdrReader::SequenceCount(size_t element_size, const char* field) {
  const uint32_t count = U32(field);
  if (count == 0) return 0;
  // Elements are aligned to their size; the padding before the first one is
  // smaller than element_size, so this bound is exact enough to reject a
  // garbage count before anyone allocates for it.
  const size_t size = std::max<size_t>(element_size, 1);
  if (count > remaining() / size) {
    Fail(field, "sequence count " + std::to_string(count) + " at byte " +
                    std::to_string(offset() - 4) + " needs " +
                    std::to_string(uint64_t{count} * size) + " byte(s), only " +
                    std::to_string(remaining()) + " left");
  }
  return count;
}

RosBytesView CdrReader::U8Sequence(const char* field) {
  const uint32_t count = SequenceCount(1, field);
  RosBytesView view;
  view.size = count;
  view.data = count > 0 ? Take(count, 1, field) : data_ + pos_;
  return view;
}

RosHeader ReadRosHeader(CdrReader* r, bool nested) {
  RosHeader h;
  h.stamp.sec = r->I32(nested ? "header.stamp.sec" : "stamp.sec");
  h.stamp.nanosec = r->U32(nested ? "header.stamp.nanosec" : "stamp.nanosec");
  h.frame_id = r->String(nested ? "header.frame_id" : "frame_id");
  return h;
}

double RosNavSatFix::h_acc_m() const {
  if (position_covariance_type == kCovarianceUnknown)
    return std::numeric_limits<double>::quiet_NaN();
  return std::sqrt(0.5 * (position_covariance_m2[0] + position_covariance_m2[4]));
}

double RosNavSatFix::v_acc_m() const {
  if (position_covariance_type == kCovarianceUnknown)
    return std::numeric_limits<double>::quiet_NaN();
  return std::sqrt(position_covariance_m2[8]);
}

RosHeader DecodeHeader(const uint8_t* data, size_t size, const char* type) {
  CdrReader r(data, size, type);
  return ReadRosHeader(&r, std::strcmp(type, "std_msgs/msg/Header") != 0);
}

RosImu DecodeImu(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "sensor_msgs/msg/Imu");
  RosImu m;
  m.header = ReadRosHeader(&r);
  r.F64s(m.orientation_xyzw.data(), 4, "orientation");
  r.F64s(m.orientation_covariance.data(), 9, "orientation_covariance");
  r.F64s(m.angular_velocity_rad_s.data(), 3, "angular_velocity");
  r.F64s(m.angular_velocity_covariance.data(), 9, "angular_velocity_covariance");
  r.F64s(m.linear_acceleration_m_s2.data(), 3, "linear_acceleration");
  r.F64s(m.linear_acceleration_covariance.data(), 9, "linear_acceleration_covariance");
  return m;
}

RosNavSatFix DecodeNavSatFix(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "sensor_msgs/msg/NavSatFix");
  RosNavSatFix m;
  m.header = ReadRosHeader(&r);
  m.status.status = r.I8("status.status");
  m.status.service = r.U16("status.service");
  m.latitude_deg = r.F64("latitude");
  m.longitude_deg = r.F64("longitude");
  m.altitude_m = r.F64("altitude");
  r.F64s(m.position_covariance_m2.data(), 9, "position_covariance");
  m.position_covariance_type = r.U8("position_covariance_type");
  return m;
}

RosRange DecodeRange(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "sensor_msgs/msg/Range");
  RosRange m;
  m.header = ReadRosHeader(&r);
  m.radiation_type = r.U8("radiation_type");
  m.field_of_view_rad = r.F32("field_of_view");
  m.min_range_m = r.F32("min_range");
  m.max_range_m = r.F32("max_range");
  m.range_m = r.F32("range");
  return m;
}

RosCompressedImage DecodeCompressedImage(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "sensor_msgs/msg/CompressedImage");
  RosCompressedImage m;
  m.header = ReadRosHeader(&r);
  m.format = r.String("format");
  m.data = r.U8Sequence("data");
  return m;
}

RosImage DecodeImage(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "sensor_msgs/msg/Image");
  RosImage m;
  m.header = ReadRosHeader(&r);
  m.height = r.U32("height");
  m.width = r.U32("width");
  m.encoding = r.String("encoding");
  m.is_bigendian = r.U8("is_bigendian");
  m.step = r.U32("step");
  m.data = r.U8Sequence("data");
  return m;
}

RosEventPacket DecodeEventPacket(const uint8_t* data, size_t size) {
  CdrReader r(data, size, "event_camera_msgs/msg/EventPacket");
  RosEventPacket m;
  m.header = ReadRosHeader(&r);
  m.height = r.U32("height");
  m.width = r.U32("width");
  m.seq = r.U64("seq");
  m.time_base = r.U64("time_base");
  m.encoding = r.String("encoding");
  m.is_bigendian = r.Bool("is_bigendian");
  m.events = r.U8Sequence("events");
  return m;
}

namespace {
struct TypeEntry {
  RosType type;
  const char* name;
};
constexpr TypeEntry kTypes[] = {
    {RosType::kHeader, "std_msgs/msg/Header"},
    {RosType::kImu, "sensor_msgs/msg/Imu"},
    {RosType::kNavSatFix, "sensor_msgs/msg/NavSatFix"},
    {RosType::kRange, "sensor_msgs/msg/Range"},
    {RosType::kCompressedImage, "sensor_msgs/msg/CompressedImage"},
    {RosType::kImage, "sensor_msgs/msg/Image"},
    {RosType::kEventPacket, "event_camera_msgs/msg/EventPacket"},
};
}  // namespace

RosType RosTypeFromName(const std::string& name) {
  for (const TypeEntry& e : kTypes)
    if (name == e.name) return e.type;
  return RosType::kUnknown;
}

const char* RosTypeName(RosType type) {
  for (const TypeEntry& e : kTypes)
    if (type == e.type) return e.name;
  return "";
}

bool IsSupportedRosType(const std::string& name) {
  return RosTypeFromName(name) != RosType::kUnknown;
}

const std::vector<std::string>& SupportedRosTypes() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const TypeEntry& e : kTypes) out.push_back(e.name);
    return out;
  }();
  return names;
}

}  // namespace evortho
