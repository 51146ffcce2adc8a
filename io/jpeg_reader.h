// JPEG decoding with libjpeg directly (OpenCV's decoder prints libjpeg's
// warnings to stderr without the file name and returns a grey-filled image
// for a truncated file). Used by ReadImage (io/image_io.h).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

struct JpegDecodeResult {
  cv::Mat image;                      // BGR or gray, 8-bit; empty on failure
  std::vector<std::string> warnings;  // libjpeg warnings, distinct, in order
  bool truncated = false;             // the data ended before the last scan
  bool unsupported = false;           // colour space this reader does not do (CMYK)
  std::string error;                  // libjpeg's fatal error, if any
};

// True when `bytes` start with the JPEG SOI marker.
bool LooksLikeJpeg(const std::string& bytes);

// Decodes a JPEG held in memory, without applying EXIF orientation.
JpegDecodeResult DecodeJpeg(const std::string& bytes);

}  // namespace evortho
