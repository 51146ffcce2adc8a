#include "io/ros2_image.h"

#include <climits>
#include <cstdint>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {
namespace {

constexpr RosImageEncoding kEncodings[] = {
    {"mono8", 1, 1, false, ""},
    {"mono16", 1, 2, false, ""},
    {"8UC1", 1, 1, false, ""},
    {"16UC1", 1, 2, false, ""},
    {"rgb8", 3, 1, true, ""},
    {"bgr8", 3, 1, false, ""},
    {"8UC3", 3, 1, false, ""},
    {"rgb16", 3, 2, true, ""},
    {"bgr16", 3, 2, false, ""},
    {"rgba8", 4, 1, true, ""},
    {"bgra8", 4, 1, false, ""},
    {"rgba16", 4, 2, true, ""},
    {"bgra16", 4, 2, false, ""},
    {"bayer_rggb8", 1, 1, false, "rggb"},
    {"bayer_bggr8", 1, 1, false, "bggr"},
    {"bayer_gbrg8", 1, 1, false, "gbrg"},
    {"bayer_grbg8", 1, 1, false, "grbg"},
    {"bayer_rggb16", 1, 2, false, "rggb"},
    {"bayer_bggr16", 1, 2, false, "bggr"},
    {"bayer_gbrg16", 1, 2, false, "gbrg"},
    {"bayer_grbg16", 1, 2, false, "grbg"},
};

constexpr const char* kField = "sensor_msgs/msg/Image.";

std::string SupportedList() {
  std::string out;
  for (const RosImageEncoding& e : kEncodings)
    out += (out.empty() ? "" : ", ") + std::string(e.name);
  return out;
}

bool HostIsBigEndian() {
  const uint16_t one = 1;
  uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 0;
}

}  // namespace

const RosImageEncoding* FindRosImageEncoding(const std::string& encoding) {
  for (const RosImageEncoding& e : kEncodings)
    if (encoding == e.name) return &e;
  return nullptr;
}

cv::Mat RosImageToMat(const RosImage& image, std::string* bayer_pattern) {
  const RosImageEncoding* enc = FindRosImageEncoding(image.encoding);
  if (enc == nullptr) {
    throw Error(
        "unsupported image encoding '" + image.encoding + "' (supported: " + SupportedList() + ")",
        "", std::string(kField) + "encoding");
  }
  if (bayer_pattern != nullptr) *bayer_pattern = enc->bayer;
  if (image.width == 0 || image.height == 0) return cv::Mat();
  if (image.width > INT_MAX / 8 || image.height > INT_MAX) {
    throw Error("image of " + std::to_string(image.width) + "x" + std::to_string(image.height) +
                    " is too large",
                "", std::string(kField) + "width");
  }
  const size_t pixel_bytes = size_t(enc->channels) * enc->bytes_per_channel;
  const size_t row_bytes = size_t{image.width} * pixel_bytes;
  if (image.step < row_bytes) {
    throw Error("step " + std::to_string(image.step) + " < width " + std::to_string(image.width) +
                    " x " + std::to_string(pixel_bytes) + " bytes for " + enc->name,
                "", std::string(kField) + "step");
  }
  // The last row may lack its padding; uint64 so garbage cannot overflow.
  const uint64_t needed = uint64_t{image.step} * (image.height - 1) + row_bytes;
  if (image.data.data == nullptr || image.data.size < needed) {
    throw Error("has " + std::to_string(image.data.size) + " bytes, " +
                    std::to_string(image.width) + "x" + std::to_string(image.height) + " " +
                    enc->name + " with step " + std::to_string(image.step) + " needs " +
                    std::to_string(needed),
                "", std::string(kField) + "data");
  }

  const int depth = enc->bytes_per_channel == 1 ? CV_8U : CV_16U;
  cv::Mat mat(int(image.height), int(image.width), CV_MAKETYPE(depth, enc->channels));
  for (int y = 0; y < mat.rows; ++y) {
    std::memcpy(mat.ptr(y), image.data.data + size_t(y) * image.step, row_bytes);
  }
  if (enc->bytes_per_channel == 2 && (image.is_bigendian != 0) != HostIsBigEndian()) {
    for (int y = 0; y < mat.rows; ++y) {
      uint16_t* p = mat.ptr<uint16_t>(y);
      const size_t n = size_t(mat.cols) * enc->channels;
      for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint16_t>((p[i] >> 8) | (p[i] << 8));
    }
  }
  if (enc->rgb_order) {
    cv::cvtColor(mat, mat, enc->channels == 3 ? cv::COLOR_RGB2BGR : cv::COLOR_RGBA2BGRA);
  }
  return mat;
}

}  // namespace evortho
