// sensor_msgs/msg/Image to cv::Mat.
//
// Encoding names follow sensor_msgs/include/sensor_msgs/image_encodings.hpp
// (ros2/common_interfaces). Pixels are row-major with `step` bytes per row
// (row padding allowed); 16-bit samples are big-endian when is_bigendian != 0.
#pragma once

#include <opencv2/core.hpp>
#include <string>

#include "io/ros2_messages.h"

namespace evortho {

// One supported encoding.
struct RosImageEncoding {
  const char* name;       // "rgb8", "bayer_rggb16", ...
  int channels;           // 1, 3 or 4
  int bytes_per_channel;  // 1 or 2
  bool rgb_order;         // R first: swapped to OpenCV's B-first order
  const char* bayer;      // "rggb", "bggr", "gbrg", "grbg"; "" if not Bayer
};

// nullptr when `encoding` is not supported.
const RosImageEncoding* FindRosImageEncoding(const std::string& encoding);

// Converts to an owned cv::Mat (a copy: the message buffer may go away):
//  mono8/mono16/8UC1/16UC1 -> CV_8UC1/CV_16UC1;
//  rgb8, bgr8, 8UC3 -> CV_8UC3 BGR; rgb16, bgr16 -> CV_16UC3 BGR;
//  rgba8, bgra8 -> CV_8UC4 BGRA; rgba16, bgra16 -> CV_16UC4 BGRA;
//  bayer_{rggb,bggr,gbrg,grbg}{8,16} -> the raw single-channel mosaic, its
//  pattern (as ROS names it, by the first two pixels of the first two rows)
//  in *bayer_pattern. Demosaic elsewhere; note that OpenCV names patterns by
//  the second row, so ROS "rggb" is OpenCV's COLOR_BayerBG2BGR.
// *bayer_pattern is "" for non-Bayer images. A 0x0 image gives an empty Mat.
// Throws evortho::Error (field "sensor_msgs/msg/Image.<field>") for an
// unknown encoding, step < width * pixel size, or too little data.
cv::Mat RosImageToMat(const RosImage& image, std::string* bayer_pattern = nullptr);

}  // namespace evortho
