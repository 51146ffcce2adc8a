// Stage 3 of SfM: descriptor matching and geometric verification.
//
// FLANN (Muja & Lowe, VISAPP 2009): randomised KD-trees for float
// descriptors (SIFT), LSH for binary ones (ORB, AKAZE). Lowe's ratio test
// (0.8) and a mutual (cross) check. Verification with OpenCV's USAC
// (Barath et al., "USAC: a universal framework...", 2013 / OpenCV 4.5+):
// a homography and a fundamental matrix are fitted; the model with more
// inliers is kept (ties favour the homography, the usual nadir case), and
// a pair needs at least `min_inliers` (20, like OpenSfM/ODM).
#pragma once

#include <string>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/flann.hpp>

#include "sfm/features.h"

namespace evortho {

struct MatchingOptions {
  // Lowe ratio: nearest / second-nearest descriptor distance must be below.
  double ratio = 0.8;
  // Keep a match only if it is also the best match in the other direction.
  bool mutual_check = true;
  // FLANN index for float descriptors (cv::flann::KDTreeIndexParams(trees)).
  cv::Ptr<cv::flann::IndexParams> float_index_params;
  // FLANN index for binary descriptors (LshIndexParams(tables, key, probe)).
  cv::Ptr<cv::flann::IndexParams> binary_index_params;
  // FLANN search parameters (checks = leaves visited; 16 costs a third of
  // 64 for ~7 % fewer verified inliers on caliterra, docs/sfm.md).
  cv::Ptr<cv::flann::SearchParams> search_params;
  // Geometric verification: RANSAC variant (cv::USAC_*), inlier threshold
  // (px), confidence, iterations.
  int ransac_method = cv::USAC_ACCURATE;
  double ransac_threshold_px = 2.0;
  double ransac_confidence = 0.999;
  int ransac_max_iterations = 10000;
  // A pair is verified with at least this many inliers ...
  int min_inliers = 20;
  // ... and at least this fraction of the putative matches.
  double min_inlier_ratio = 0.1;
  // Threads over pairs (0 = OpenMP default).
  int num_threads = 0;

  MatchingOptions();
  bool Check(std::string* error) const;
};

enum class TwoViewModel { kNone, kHomography, kFundamental };

struct TwoViewGeometry {
  int image_a = 0, image_b = 0;  // indices into scene.images
  int num_putative = 0;
  TwoViewModel model = TwoViewModel::kNone;
  int num_homography_inliers = 0;
  int num_fundamental_inliers = 0;
  cv::Mat H;  // 3x3 CV_64F, b_from_a pixels (when fitted)
  cv::Mat F;  // 3x3 CV_64F, x_b^T F x_a = 0 (when fitted)
  // Inlier keypoint index pairs (a, b) of the kept model.
  std::vector<std::pair<int, int>> inliers;
  bool verified() const { return model != TwoViewModel::kNone; }
};

struct MatchingSummary {
  int num_pairs = 0;
  int num_verified = 0;
  int num_homography = 0;  // verified pairs where the homography won
  int64_t num_inlier_matches = 0;
  int median_inliers = 0;
  double seconds = 0;
};

// Putative matches (ratio + mutual) between two feature sets; indices a, b.
std::vector<std::pair<int, int>> MatchDescriptors(const MatchingOptions& options,
                                                  const ImageFeatures& a,
                                                  const ImageFeatures& b);

// Verification of putative matches.
TwoViewGeometry VerifyMatches(const MatchingOptions& options, const ImageFeatures& a,
                              const ImageFeatures& b,
                              const std::vector<std::pair<int, int>>& putative);

// Matches and verifies all pairs; returns only the verified ones.
std::vector<TwoViewGeometry> MatchPairs(const MatchingOptions& options,
                                        const std::vector<ImageFeatures>& features,
                                        const std::vector<std::pair<int, int>>& pairs,
                                        MatchingSummary* summary = nullptr);

}  // namespace evortho
