// Blending of warped frames inside one output region (tile + margin).
// Multiband: Burt & Adelson, "A Multiresolution Spline With Application to
// Image Mosaics", ACM TOG 2(4), 1983 -- Laplacian pyramids of the images
// combined with Gaussian pyramids of the seam masks, then collapsed.
// Feather: seam masks blurred by a Gaussian, normalised weighted average.
// Done per tile with a margin of BlendMargin() px and pyramid levels aligned
// to the global grid, so tiles agree with a whole-canvas blend.
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

enum class BlendMode { kNone, kFeather, kMultiband };

std::string BlendModeName(BlendMode mode);
// "none", "feather", "multiband"; throws evortho::Error otherwise.
BlendMode BlendModeFromName(const std::string& name);

struct BlendOptions {
  BlendMode mode = BlendMode::kMultiband;
  // Pyramid levels below full resolution (multiband); transitions are about
  // 2^levels px wide. The tile size must be a multiple of 2^levels.
  int levels = 4;
  // Gaussian sigma of the seam feathering (px, feather mode).
  double feather_px = 6.0;

  bool Check(std::string* error) const;
};

// Margin (px, a multiple of 16 and of 2^levels) a region needs around a
// tile so that the tile's blend does not depend on where the region ends.
int BlendMargin(const BlendOptions& options);

// Fills the pixels where `valid` (CV_8U) is 0 by push-pull interpolation of
// the valid ones (smooth continuation; keeps Laplacian pyramids clean).
void FillInvalid(const cv::Mat& valid, cv::Mat* image);

// Blends float images (same size and type, complete: invalid pixels already
// filled) with CV_8U seam masks (disjoint; their union may leave holes,
// where `fallback` is used).
cv::Mat BlendImages(const BlendOptions& options, const std::vector<cv::Mat>& images,
                    const std::vector<cv::Mat>& masks, const cv::Mat& fallback);

// The same blend fed one image at a time, so that memory does not grow
// with the number of frames in a region (BlendImages is built on it).
class Blender {
 public:
  Blender(const BlendOptions& options, const cv::Mat& fallback);
  // `image` as for BlendImages (float, complete), `mask` CV_8U.
  void Add(const cv::Mat& image, const cv::Mat& mask);
  cv::Mat Result() const;

 private:
  BlendOptions options_;
  int channels_ = 1;
  cv::Mat out_;                           // kNone: the composite so far
  cv::Mat acc_, wsum_;                    // kFeather
  std::vector<cv::Mat> bands_, weights_;  // kMultiband, per level
};

}  // namespace evortho
