// Image reading and writing (OpenCV for PNG/JPEG/TIFF). 8- or 16-bit, gray or
// colour; colour images are returned as BGR like OpenCV.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

// Reads an image unchanged (8/16-bit, 1/3/4 channels; alpha dropped).
// Throws evortho::Error naming the file when it is missing, corrupt or
// truncated (a JPEG without its end, which decoders fill with grey). JPEGs
// are decoded with libjpeg directly so that its warnings (e.g. "Corrupt JPEG
// data") reach `warnings` instead of stderr; they are dropped when it is null.
cv::Mat ReadImage(const std::string& path, std::vector<std::string>* warnings = nullptr);

// Reads an image reduced by `factor` (1, 2, 4 or 8): JPEG files are decoded
// at that scale by the decoder itself (libjpeg's scaled inverse DCT: pixel
// i covers pixels [factor i, factor i + factor) of the full image, at a
// fraction of the time and memory of a full decode), as 8-bit BGR; other
// formats, and factor 1, as ReadImage. Returns the factor applied (1 when
// the file was read at full resolution) in `applied`.
cv::Mat ReadImageReduced(const std::string& path, int factor, int* applied);

// Writes an image atomically: to a temporary name, then rename.
void WriteImageAtomic(const std::string& path, const cv::Mat& image);

// Converts any image to 8-bit gray (16-bit scaled by 1/257).
cv::Mat ToGray8(const cv::Mat& image);

// An 8-bit copy of `image` for viewing (previews, report pictures): 8-bit
// images are returned as they are; 16-bit ones are stretched linearly so
// that the `low_percent` and `high_percent` percentiles of all channels
// over the pixels where `valid` (CV_8U, empty = all) is non-zero map to 0
// and 255 (one range for every channel keeps the colours; a narrow 16-bit
// range, e.g. thermal, fills the 8-bit scale). Pixels outside `valid` are 0.
cv::Mat StretchForDisplay(const cv::Mat& image, const cv::Mat& valid = cv::Mat(),
                          double low_percent = 0.5, double high_percent = 99.5);

// Image file extensions accepted in a frames folder (lower case).
bool IsImageFileName(const std::string& name);

// A temporary sibling name for atomic writes: "<dir>/.<name>.tmp<pid><ext>".
// The pid keeps concurrent runs apart; RemoveStaleTemporaries() finds the
// ones a killed run left.
std::string TemporaryPathFor(const std::string& final_path);
// Removes the temporaries of `final_path` ("<dir>/.<name>.tmp<pid>*") whose
// process is gone (a run killed by SIGKILL or a power cut), or every stale
// temporary in `final_path` when it is a folder. Returns the paths removed.
std::vector<std::string> RemoveStaleTemporaries(const std::string& final_path);
// Renames tmp -> final (throws evortho::Error on failure).
void CommitTemporary(const std::string& tmp_path, const std::string& final_path);
// Writes `text` to a temporary sibling, then renames it onto `path`; on
// failure removes the temporary and throws evortho::Error naming `path`.
void WriteTextFileAtomic(const std::string& path, const std::string& text);

}  // namespace evortho
