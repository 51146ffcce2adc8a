// Stage 1 of SfM: local features per image.
//
// SIFT (Lowe, IJCV 2004) from OpenCV 4.6 with RootSIFT normalisation
// (Arandjelovic & Zisserman, "Three things everyone should know to improve
// object retrieval", CVPR 2012) by default; ORB and AKAZE as options.
// Input is contrast-normalised (percentile stretch + CLAHE) so that dark,
// noisy or event-reconstructed frames still yield features. Features are
// found at a working resolution (default 3 MP: 12 MP images at half size,
// JPEGs decoded at that size by the decoder) and returned in full-resolution
// pixels: cameras, SfM and the orthomosaic stay at full resolution. Results
// are cached per image in a work folder, keyed by the image file (path,
// size, mtime) or pixels and by every option that changes the result.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/scene.h"

namespace evortho {

enum class FeatureType { kSift, kOrb, kAkaze };
std::string FeatureTypeName(FeatureType type);
// "sift", "orb", "akaze"; throws evortho::Error otherwise.
FeatureType FeatureTypeFromName(const std::string& name);

enum class ContrastNormalization {
  kNone,          // gray conversion only
  kStretch,       // percentile stretch to 8 bit
  kStretchClahe,  // percentile stretch, then CLAHE
};

struct FeatureOptions {
  FeatureType type = FeatureType::kSift;
  // RootSIFT: L1-normalise, then square root (SIFT only).
  bool root_sift = true;
  // Target keypoints per megapixel of the working image (see below). The
  // seeds ask for >= 12000 at 2048x1536 (3.1 MP), i.e. ~3900 per MP: 12000
  // at the default 3 MP working resolution, 3000 at 1000x750.
  double features_per_megapixel = 4000;
  // Bounds of the per-image target (keypoints).
  int min_features = 1000;
  int max_features = 16000;
  // Working resolution: images larger than this (megapixels) are
  // downscaled to it for extraction (0 = full resolution). Keypoints are
  // returned in full-resolution pixels. 3 MP: 4000x3000 at half size (SIFT's
  // pyramids, built at twice the size, take ~0.7 GB there; 1.8 GB at
  // 3200x2400).
  double working_megapixels = 3.0;
  // Also cap the working image's longest side (px; 0 = no cap).
  int max_image_size_px = 0;
  // Images are extracted in parallel only while their estimated working
  // memory (SIFT's pyramids: ~230 bytes per working pixel, plus the decoded
  // image) fits in this budget (MB; 0 = no limit); one image larger than it
  // runs alone. Same output for any budget and thread count.
  double max_parallel_memory_mb = 600;
  ContrastNormalization contrast = ContrastNormalization::kStretchClahe;
  // Percentiles (0..100) mapped to 0 and 255 by the stretch.
  double stretch_low_percent = 0.5;
  double stretch_high_percent = 99.5;
  // CLAHE clip limit and tile grid (tiles per side).
  double clahe_clip_limit = 2.0;
  int clahe_tile_grid = 8;
  // SIFT detector: contrast threshold (OpenCV default 0.04; lower finds
  // features in flat/dark images, the count cap keeps the strongest),
  // edge threshold, octave layers, base sigma.
  double sift_contrast_threshold = 0.01;
  double sift_edge_threshold = 10;
  int sift_octave_layers = 3;
  double sift_sigma = 1.6;
  // ORB: pyramid scale factor, levels, FAST threshold (grey levels).
  double orb_scale_factor = 1.2;
  int orb_levels = 8;
  int orb_fast_threshold = 10;
  // AKAZE detector response threshold (OpenCV default 0.001).
  double akaze_threshold = 0.0003;
  // Threads over images (0 = OpenMP default).
  int num_threads = 0;

  bool Check(std::string* error) const;
  // A string of every field that changes the result (the cache key).
  std::string CacheKey() const;
};

// Features of one image. Keypoints in full-resolution pixels (pixel centres
// at integer coordinates).
struct ImageFeatures {
  int width = 0, height = 0;
  std::vector<Eigen::Vector2f> keypoints;
  std::vector<float> scales;                         // keypoint size, px
  std::vector<Eigen::Matrix<uint8_t, 3, 1>> colors;  // RGB at the keypoint
  cv::Mat descriptors;                               // one row per keypoint; CV_32F (SIFT) or CV_8U
  bool IsBinary() const { return descriptors.type() == CV_8U; }
  size_t size() const { return keypoints.size(); }
};

struct FeatureSummary {
  int num_images = 0;
  int num_extracted = 0;  // computed now
  int num_cached = 0;     // read from the cache
  int num_failed = 0;     // unreadable images (empty features, warned)
  int64_t total_keypoints = 0;
  int median_keypoints = 0;
  double median_working_megapixels = 0;  // of the images extracted now
  double seconds = 0;
};

// Extracts features for all images of `scene` (pixels from Image::pixels or
// Image::path). `cache_dir` empty disables the cache; `read_cache` false
// extracts every image again (and rewrites the cache). `features` gets one
// entry per scene image, in order.
FeatureSummary ExtractFeatures(const FeatureOptions& options, const Scene& scene,
                               const std::string& cache_dir, std::vector<ImageFeatures>* features,
                               bool read_cache = true);

// Extraction for one in-memory image (any depth/channels) at the working
// resolution.
ImageFeatures ExtractImageFeatures(const FeatureOptions& options, const cv::Mat& image);
// The same for an image already reduced by an integer `reduction` (pixel i
// covers full pixels [reduction i, reduction i + reduction), as
// ReadImageReduced returns it) from a full_width x full_height original.
ImageFeatures ExtractImageFeatures(const FeatureOptions& options, const cv::Mat& image,
                                   int full_width, int full_height, int reduction);

// Full-resolution pixels per working pixel (>= 1) for a width x height
// image, and the JPEG decoder reduction (1, 2, 4, 8: the largest power of
// two not above it).
double WorkingScale(const FeatureOptions& options, int width, int height);
int DecodeReduction(double working_scale);

// Contrast normalisation to 8-bit gray as used before detection.
cv::Mat NormalizeContrast(const FeatureOptions& options, const cv::Mat& image);

// Cache file I/O (binary). ReadFeatureCache returns false when the file is
// absent, corrupt or was written with another key.
bool ReadFeatureCache(const std::string& path, uint64_t key, ImageFeatures* features);
void WriteFeatureCache(const std::string& path, uint64_t key, const ImageFeatures& features);

// The key of an image's cache entry: its file (path, size, mtime) or its
// in-memory pixels, and every option that changes its features.
uint64_t ImageFeatureCacheKey(const FeatureOptions& options, const Image& image);

// 64-bit FNV-1a hash.
uint64_t Fnv1a64(const void* data, size_t size, uint64_t seed = 1469598103934665603ull);

}  // namespace evortho
