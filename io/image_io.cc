#include "io/image_io.h"

#include <signal.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "io/jpeg_reader.h"

namespace evortho {

namespace {

std::string ReadFileBytes(const std::string& path, size_t max_bytes) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot open image (unreadable)", path);
  if (max_bytes != std::string::npos) {
    std::string head(max_bytes, '\0');
    f.read(&head[0], static_cast<std::streamsize>(max_bytes));
    head.resize(static_cast<size_t>(f.gcount()));
    return head;
  }
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// TIFF and PNG: OpenCV's decoders fail on missing data (libpng and libtiff
// errors), so an empty result is the corrupt/truncated signal.
cv::Mat DecodeWithOpenCv(const std::string& path) {
  cv::Mat img;
  try {
    img = cv::imread(path, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
  } catch (const cv::Exception& e) {
    throw Error(std::string("cannot decode image: ") + e.what(), path);
  }
  if (img.empty()) throw Error("cannot decode image (corrupt, truncated or unsupported)", path);
  return img;
}

}  // namespace

cv::Mat ReadImage(const std::string& path, std::vector<std::string>* warnings) {
  if (!std::filesystem::exists(path)) throw Error("file not found", path);
  const std::string magic = ReadFileBytes(path, 3);
  if (magic.empty()) throw Error("empty image file", path);
  cv::Mat img;
  if (LooksLikeJpeg(magic)) {
    const std::string bytes = ReadFileBytes(path, std::string::npos);
    JpegDecodeResult r = DecodeJpeg(bytes);
    if (!r.error.empty()) throw Error("corrupt JPEG (libjpeg: " + r.error + ")", path);
    if (r.truncated)
      throw Error(Str() << "truncated JPEG (" << bytes.size()
                        << " bytes; libjpeg: premature end of data, the rest would be grey)",
                  path);
    if (warnings)
      for (const std::string& w : r.warnings) warnings->push_back("libjpeg: " + w);
    img = r.unsupported ? DecodeWithOpenCv(path) : std::move(r.image);
  } else {
    img = DecodeWithOpenCv(path);
  }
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
  const int flag = factor == 2   ? cv::IMREAD_REDUCED_COLOR_2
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
  const std::string name =
      "." + p.filename().string() + ".tmp" + std::to_string(::getpid()) + p.extension().string();
  return (p.parent_path() / name).string();
}

namespace {

// The pid in a temporary's name ".<name>.tmp<pid>...", or -1 when `file` is
// not one (for `name`, or for any name when `name` is empty).
long TemporaryPid(const std::string& file, const std::string& name) {
  if (file.size() < 2 || file[0] != '.') return -1;
  size_t at;
  if (!name.empty()) {
    const std::string prefix = "." + name + ".";
    if (file.compare(0, prefix.size(), prefix) != 0) return -1;
    at = file.find(".tmp", prefix.size() - 1);
  } else {
    at = file.rfind(".tmp");
  }
  if (at == std::string::npos) return -1;
  size_t i = at + 4, j = i;
  while (j < file.size() && std::isdigit(static_cast<unsigned char>(file[j]))) ++j;
  if (j == i || j - i > 9) return -1;
  return std::stol(file.substr(i, j - i));
}

bool ProcessAlive(long pid) {
  return pid == ::getpid() || ::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM;
}

}  // namespace

std::vector<std::string> RemoveStaleTemporaries(const std::string& final_path) {
  namespace fs = std::filesystem;
  std::vector<std::string> removed;
  std::error_code ec;
  const fs::path p(final_path);
  const bool folder = fs::is_directory(p, ec);
  const fs::path dir = folder ? p : (p.parent_path().empty() ? fs::path(".") : p.parent_path());
  const std::string name = folder ? "" : p.filename().string();
  for (fs::directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string file = it->path().filename().string();
    const long pid = TemporaryPid(file, name);
    if (pid <= 0 || ProcessAlive(pid)) continue;
    std::error_code rm;
    if (it->is_regular_file(rm) && fs::remove(it->path(), rm))
      removed.push_back(it->path().string());
  }
  std::sort(removed.begin(), removed.end());
  return removed;
}

void CommitTemporary(const std::string& tmp_path, const std::string& final_path) {
  std::error_code ec;
  std::filesystem::rename(tmp_path, final_path, ec);
  if (ec) {
    const std::string why = ec.message();  // before remove() resets ec ("Success")
    std::filesystem::remove(tmp_path, ec);
    throw Error("cannot move finished file into place: " + why, final_path);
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

cv::Mat StretchForDisplay(const cv::Mat& image, const cv::Mat& valid, double low_percent,
                          double high_percent) {
  if (image.depth() == CV_8U) return image;
  EVORTHO_CHECK(image.depth() == CV_16U);
  EVORTHO_CHECK(valid.empty() || (valid.type() == CV_8U && valid.size() == image.size()));
  // Histogram of every channel's 16-bit values over the valid pixels.
  std::vector<int64_t> hist(65536, 0);
  int64_t n = 0;
  const int ch = image.channels();
  for (int r = 0; r < image.rows; ++r) {
    const uint16_t* p = image.ptr<uint16_t>(r);
    const uchar* v = valid.empty() ? nullptr : valid.ptr<uchar>(r);
    for (int c = 0; c < image.cols; ++c) {
      if (v && !v[c]) continue;
      for (int k = 0; k < ch; ++k) ++hist[p[c * ch + k]];
      n += ch;
    }
  }
  int lo = 0, hi = 65535;
  if (n > 0) {
    const double want_lo = n * low_percent / 100.0, want_hi = n * high_percent / 100.0;
    int64_t acc = 0;
    bool found_lo = false;
    for (int b = 0; b < 65536; ++b) {
      acc += hist[b];
      if (!found_lo && acc > want_lo) {
        lo = b;
        found_lo = true;
      }
      if (acc >= want_hi) {
        hi = b;
        break;
      }
    }
  }
  if (hi <= lo) hi = lo + 1;
  cv::Mat out;
  image.convertTo(out, CV_8U, 255.0 / (hi - lo), -lo * 255.0 / (hi - lo));
  if (!valid.empty()) out.setTo(cv::Scalar::all(0), valid == 0);
  return out;
}

bool IsImageFileName(const std::string& name) {
  std::string ext = std::filesystem::path(name).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff";
}

}  // namespace evortho
