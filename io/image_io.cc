#include "io/image_io.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"

namespace evortho {

cv::Mat ReadImage(const std::string& path) {
  if (!std::filesystem::exists(path)) throw Error("file not found", path);
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    throw Error(std::string("cannot decode image: ") + e.what(), path);
  }
  if (img.empty()) throw Error("cannot decode image (corrupt or unsupported)", path);
  if (img.depth() != CV_8U && img.depth() != CV_16U)
    throw Error("unsupported pixel depth (expected 8- or 16-bit)", path);
  if (img.channels() == 4) cv::cvtColor(img, img, cv::COLOR_BGRA2BGR);
  if (img.channels() == 2) {
    std::vector<cv::Mat> ch;
    cv::split(img, ch);
    img = ch[0];
  }
  return img;
}

cv::Mat ReadImageReduced(const std::string& path, int factor, int* applied) {
  if (factor != 1 && factor != 2 && factor != 4 && factor != 8)
    throw Error("image reduction factor must be 1, 2, 4 or 8", path);
  *applied = 1;
  if (factor == 1) return ReadImage(path);
  unsigned char magic[3] = {0, 0, 0};
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw Error("file not found", path);
    in.read(reinterpret_cast<char*>(magic), 3);
  }
  const bool jpeg = magic[0] == 0xFF && magic[1] == 0xD8 && magic[2] == 0xFF;
  if (!jpeg) return ReadImage(path);
  const int flag = factor == 2 ? cv::IMREAD_REDUCED_COLOR_2
                   : factor == 4 ? cv::IMREAD_REDUCED_COLOR_4
                                 : cv::IMREAD_REDUCED_COLOR_8;
  cv::Mat img;
  try {
    img = cv::imread(path, flag | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    throw Error(std::string("cannot decode image: ") + e.what(), path);
  }
  if (img.empty()) throw Error("cannot decode image (corrupt or unsupported)", path);
  *applied = factor;
  return img;
}

std::string TemporaryPathFor(const std::string& final_path) {
  const std::filesystem::path p(final_path);
  const std::string name = "." + p.filename().string() + ".tmp" +
                           std::to_string(::getpid()) + p.extension().string();
  return (p.parent_path() / name).string();
}

void CommitTemporary(const std::string& tmp_path, const std::string& final_path) {
  std::error_code ec;
  std::filesystem::rename(tmp_path, final_path, ec);
  if (ec) {
    std::filesystem::remove(tmp_path, ec);
    throw Error("cannot move finished file into place: " + ec.message(),
                final_path);
  }
}

void WriteTextFileAtomic(const std::string& path, const std::string& text) {
  const std::string tmp = TemporaryPathFor(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    f << text;
    if (!f) {
      f.close();
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("cannot write file", path);
    }
  }
  CommitTemporary(tmp, path);
}

void WriteImageAtomic(const std::string& path, const cv::Mat& image) {
  const std::string tmp = TemporaryPathFor(path);
  bool ok = false;
  try {
    ok = cv::imwrite(tmp, image);
  } catch (const cv::Exception& e) {
    ok = false;
  }
  if (!ok) {
    std::error_code ec;
    std::filesystem::remove(tmp, ec);
    throw Error("cannot write image", path);
  }
  CommitTemporary(tmp, path);
}

cv::Mat ToGray8(const cv::Mat& image) {
  cv::Mat gray;
  if (image.channels() == 3)
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  else if (image.channels() == 4)
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  else
    gray = image;
  if (gray.depth() == CV_16U) gray.convertTo(gray, CV_8U, 1.0 / 257.0);
  return gray;
}

bool IsImageFileName(const std::string& name) {
  std::string ext = std::filesystem::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" ||
         ext == ".tiff";
}

}  // namespace evortho
