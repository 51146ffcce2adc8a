// Decoding of the ROS 2 messages the EvMAPPER rig records (rosbag2, MCAP
// storage, CDR serialization), without any ROS installation.
//
// Wire format: OMG CDR as ROS 2 middlewares write it (XCDR1; DDS-XTypes 1.3
// §7.4 and CORBA 3.x "CDR transfer syntax"):
//  * 4-byte encapsulation header: byte 0 = 0, byte 1 = kind (0x01 CDR_LE,
//    0x00 CDR_BE; 0x07/0x06 PLAIN_CDR2 LE/BE), bytes 2-3 options (ignored).
//  * Then the fields in declaration order. Each primitive is aligned to its
//    size (XCDR1: at most 8; XCDR2: at most 4), counted from the byte after
//    the encapsulation header ("origin"), not from the buffer start.
//  * string = u32 length including the NUL, the bytes, the NUL.
//  * T[] = u32 count + elements (each aligned as T); T[N] has no count.
//  * Nested messages are inlined field by field (ROS messages are "final"
//    structs: no DHEADER, also not in PLAIN_CDR2).
//
// Message definitions (ros2/common_interfaces, rcl_interfaces and
// ros-event-camera/event_camera_msgs msg_ros2/):
//  builtin_interfaces/msg/Time: int32 sec, uint32 nanosec
//  std_msgs/msg/Header: builtin_interfaces/Time stamp, string frame_id
//  geometry_msgs/msg/Quaternion: float64 x, y, z, w
//  geometry_msgs/msg/Vector3: float64 x, y, z
//  sensor_msgs/msg/Imu: Header header, Quaternion orientation,
//    float64[9] orientation_covariance, Vector3 angular_velocity,
//    float64[9] angular_velocity_covariance, Vector3 linear_acceleration,
//    float64[9] linear_acceleration_covariance
//  sensor_msgs/msg/NavSatStatus: int8 status, uint16 service
//  sensor_msgs/msg/NavSatFix: Header header, NavSatStatus status,
//    float64 latitude, longitude, altitude, float64[9] position_covariance,
//    uint8 position_covariance_type
//  sensor_msgs/msg/Range: Header header, uint8 radiation_type,
//    float32 field_of_view, min_range, max_range, range
//  sensor_msgs/msg/CompressedImage: Header header, string format,
//    uint8[] data   (layout of Humble/Jazzy, which recorded the EvMAPPER
//    bags; a later rolling revision adds height/width/pixel_format/... — such
//    bags must be told apart by the MCAP schema text, not by the type name)
//  sensor_msgs/msg/Image: Header header, uint32 height, uint32 width,
//    string encoding, uint8 is_bigendian, uint32 step, uint8[] data
//  event_camera_msgs/msg/EventPacket: Header header, uint32 height,
//    uint32 width, uint64 seq, uint64 time_base, string encoding,
//    bool is_bigendian, uint8[] events
//
// Errors: every malformed input throws evortho::Error with field() set to
// "<type>.<field>" (e.g. "sensor_msgs/msg/Imu.angular_velocity") and a message
// giving byte offsets from the start of the buffer (encapsulation header
// included). File names are not known here: callers rethrow as
// Error(e.message(), path, e.field()).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace evortho {

// A read-only window into the caller's buffer (no copy). Valid only while
// that buffer lives.
struct RosBytesView {
  const uint8_t* data = nullptr;
  size_t size = 0;
};

// builtin_interfaces/msg/Time.
struct RosTime {
  int32_t sec = 0;
  uint32_t nanosec = 0;
  int64_t ns() const { return int64_t{sec} * 1000000000 + int64_t{nanosec}; }
  double seconds() const { return sec + nanosec * 1e-9; }
};

// std_msgs/msg/Header.
struct RosHeader {
  RosTime stamp;
  std::string frame_id;
  double stamp_s() const { return stamp.seconds(); }
  int64_t stamp_ns() const { return stamp.ns(); }
};

// sensor_msgs/msg/Imu. Covariances are row-major 3x3 about x, y, z;
// element 0 = -1 means "no estimate" (ROS convention).
struct RosImu {
  RosHeader header;
  std::array<double, 4> orientation_xyzw = {0, 0, 0, 1};
  std::array<double, 9> orientation_covariance = {};
  std::array<double, 3> angular_velocity_rad_s = {};
  std::array<double, 9> angular_velocity_covariance = {};  // (rad/s)^2
  std::array<double, 3> linear_acceleration_m_s2 = {};
  std::array<double, 9> linear_acceleration_covariance = {};  // (m/s^2)^2
};

// sensor_msgs/msg/NavSatStatus.
struct RosNavSatStatus {
  static constexpr int8_t kStatusUnknown = -2;
  static constexpr int8_t kStatusNoFix = -1;
  static constexpr int8_t kStatusFix = 0;
  static constexpr int8_t kStatusSbasFix = 1;
  static constexpr int8_t kStatusGbasFix = 2;
  static constexpr uint16_t kServiceGps = 1, kServiceGlonass = 2, kServiceCompass = 4,
                            kServiceGalileo = 8;
  int8_t status = kStatusUnknown;
  uint16_t service = 0;  // bit mask of kService*
};

// sensor_msgs/msg/NavSatFix (WGS 84; covariance ENU row-major, m^2).
struct RosNavSatFix {
  static constexpr uint8_t kCovarianceUnknown = 0;
  static constexpr uint8_t kCovarianceApproximated = 1;
  static constexpr uint8_t kCovarianceDiagonalKnown = 2;
  static constexpr uint8_t kCovarianceKnown = 3;

  RosHeader header;
  RosNavSatStatus status;
  double latitude_deg = 0;
  double longitude_deg = 0;
  double altitude_m = 0;  // above the ellipsoid; NaN when unknown
  std::array<double, 9> position_covariance_m2 = {};
  uint8_t position_covariance_type = kCovarianceUnknown;

  bool has_fix() const { return status.status >= RosNavSatStatus::kStatusFix; }
  // 1-sigma horizontal accuracy sqrt((c_ee + c_nn) / 2); NaN when the
  // covariance type is unknown.
  double h_acc_m() const;
  // 1-sigma vertical accuracy sqrt(c_uu); NaN when the type is unknown.
  double v_acc_m() const;
};

// sensor_msgs/msg/Range.
struct RosRange {
  static constexpr uint8_t kUltrasound = 0;
  static constexpr uint8_t kInfrared = 1;
  RosHeader header;
  uint8_t radiation_type = kUltrasound;
  float field_of_view_rad = 0;
  float min_range_m = 0;
  float max_range_m = 0;
  float range_m = 0;  // +-Inf for fixed-distance rangers (REP 117)
};

// sensor_msgs/msg/CompressedImage ("jpeg", "png", "bayer_rggb8; png
// compressed", ...). data points into the decoded buffer.
struct RosCompressedImage {
  RosHeader header;
  std::string format;
  RosBytesView data;
};

// sensor_msgs/msg/Image. data (step * height bytes) points into the buffer.
// See io/ros2_image.h to turn it into a cv::Mat.
struct RosImage {
  RosHeader header;
  uint32_t height = 0;
  uint32_t width = 0;
  std::string encoding;  // sensor_msgs/image_encodings.hpp names
  uint8_t is_bigendian = 0;
  uint32_t step = 0;  // bytes per row, >= width * bytes per pixel
  RosBytesView data;
};

// event_camera_msgs/msg/EventPacket. events points into the buffer. For
// encoding "evt3" time_base is undefined: sensor time comes from decoding the
// words, with decoder state kept across packets.
struct RosEventPacket {
  RosHeader header;
  uint32_t height = 0;
  uint32_t width = 0;
  uint64_t seq = 0;
  uint64_t time_base = 0;
  std::string encoding;
  bool is_bigendian = false;
  RosBytesView events;
};

// Bounds-checked CDR reader over one serialized message (encapsulation
// header included). Every read throws evortho::Error naming
// "<type>.<field>" instead of reading past the end.
class CdrReader {
 public:
  // Parses the encapsulation header. `type` is the ROS type name used in
  // errors; it must outlive the reader (string literals do).
  CdrReader(const uint8_t* data, size_t size, const char* type);

  uint8_t U8(const char* field);
  int8_t I8(const char* field) { return static_cast<int8_t>(U8(field)); }
  bool Bool(const char* field) { return U8(field) != 0; }
  uint16_t U16(const char* field);
  int16_t I16(const char* field) { return static_cast<int16_t>(U16(field)); }
  uint32_t U32(const char* field);
  int32_t I32(const char* field) { return static_cast<int32_t>(U32(field)); }
  uint64_t U64(const char* field);
  int64_t I64(const char* field) { return static_cast<int64_t>(U64(field)); }
  float F32(const char* field);
  double F64(const char* field);
  // n consecutive float64 (a fixed array T[N] or a run of fields).
  void F64s(double* out, size_t n, const char* field);
  std::string String(const char* field);
  // uint8[] / byte[] as a view into the buffer (no copy).
  RosBytesView U8Sequence(const char* field);
  // Count of a T[] with elements of `element_size` bytes (aligned, checked
  // against the remaining bytes). The caller then reads the elements.
  uint32_t SequenceCount(size_t element_size, const char* field);

  bool big_endian() const { return big_endian_; }
  size_t offset() const { return kHeaderSize + pos_; }  // from buffer start
  size_t remaining() const { return size_ - pos_; }

  static constexpr size_t kHeaderSize = 4;

 private:
  // Aligns to min(align, max_align_) and returns a pointer to n bytes.
  const uint8_t* Take(size_t n, size_t align, const char* field);
  [[noreturn]] void Fail(const char* field, const std::string& message) const;

  const uint8_t* data_ = nullptr;  // origin: first byte after the header
  size_t size_ = 0;                // bytes after the header
  size_t pos_ = 0;
  size_t max_align_ = 8;
  bool big_endian_ = false;
  const char* type_ = "";
};

// Reads std_msgs/Header fields; nested = the "header" field of a message
// (errors then name "header.stamp.sec" rather than "stamp.sec").
RosHeader ReadRosHeader(CdrReader* reader, bool nested = true);

// Decoders of one CDR-serialized message each (data includes the
// encapsulation header). Trailing bytes after the last field are allowed
// (middlewares pad). Views in the result point into `data`.
// DecodeHeader also reads the leading header of any message that starts with
// one (all types below): pass that type name for the error messages.
RosHeader DecodeHeader(const uint8_t* data, size_t size, const char* type = "std_msgs/msg/Header");
RosImu DecodeImu(const uint8_t* data, size_t size);
RosNavSatFix DecodeNavSatFix(const uint8_t* data, size_t size);
RosRange DecodeRange(const uint8_t* data, size_t size);
RosCompressedImage DecodeCompressedImage(const uint8_t* data, size_t size);
RosImage DecodeImage(const uint8_t* data, size_t size);
RosEventPacket DecodeEventPacket(const uint8_t* data, size_t size);

// The message types decoded here, by their ROS 2 names
// ("sensor_msgs/msg/Imu", ...). Other types (e.g. the rig's /flir/meta)
// are listed by the inspector as skipped.
enum class RosType {
  kUnknown,
  kHeader,
  kImu,
  kNavSatFix,
  kRange,
  kCompressedImage,
  kImage,
  kEventPacket,
};
RosType RosTypeFromName(const std::string& name);  // kUnknown if unsupported
const char* RosTypeName(RosType type);             // "" for kUnknown
bool IsSupportedRosType(const std::string& name);
const std::vector<std::string>& SupportedRosTypes();

}  // namespace evortho
