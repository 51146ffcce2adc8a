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

#include "sfm/features.h"

namespace evortho {

struct MatchingOptions {
  // Lowe ratio: nearest / second-nearest descriptor distance must be below.
  double ratio = 0.8;
  // Keep a match only if it is also the best match in the other direction.
  bool mutual_check = true;
  // FLANN index for float descriptors: randomised KD-trees.
  int kd_trees = 4;
  // FLANN index for binary descriptors: LSH tables, key bits, multi-probe
  // level.
  int lsh_tables = 6;
  int lsh_key_bits = 12;
  int lsh_probe_level = 1;
  // Leaves visited per query (FLANN "checks"): the floor of the scaled
  // count below, and the count for binary descriptors.
  int min_checks = 16;
  // KD-tree checks per 1000 descriptors of the searched image: a fixed
  // count finds fewer true nearest neighbours as the trees grow. checks =
  // max(min_checks, this x n / 1000); 0 = fixed checks. 11 (33
  // checks at 3000 RootSIFT) keeps 94-97 % of the inliers of exact search
  // on seneca and caliterra where a fixed 16 kept 85-92 %; 20 keeps 98-99 %
  // for about 1.3x the matching CPU of 11 (bench/matching_diagnostic,
  // docs/sfm.md). Float descriptors only; a scaled search keeps FLANN's
  // default eps (0).
  double checks_per_1000_descriptors = 11;
  // Exact nearest neighbours (cv::BFMatcher, L2 or Hamming) instead of
  // FLANN: the reference of bench/matching_diagnostic, slower.
  bool brute_force = false;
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

// How many matches survive each step of descriptor matching (one pair).
struct MatchStageCounts {
  int num_a = 0, num_b = 0;  // descriptors (every one is a query)
  int ratio_ab = 0;          // a -> b nearest neighbours passing the ratio test
  int ratio_ba = 0;          // b -> a (0 without the mutual check)
  int mutual = 0;            // a -> b matches that are also b's best (= putative)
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
// `counts`, when given, gets the number left after each step.
std::vector<std::pair<int, int>> MatchDescriptors(const MatchingOptions& options,
                                                  const ImageFeatures& a, const ImageFeatures& b,
                                                  MatchStageCounts* counts = nullptr);

// Verification of putative matches.
TwoViewGeometry VerifyMatches(const MatchingOptions& options, const ImageFeatures& a,
                              const ImageFeatures& b,
                              const std::vector<std::pair<int, int>>& putative);

// Matches and verifies all pairs; returns only the verified ones. `failed`,
// when given, gets the others (counts and fitted models, no inliers).
std::vector<TwoViewGeometry> MatchPairs(const MatchingOptions& options,
                                        const std::vector<ImageFeatures>& features,
                                        const std::vector<std::pair<int, int>>& pairs,
                                        MatchingSummary* summary = nullptr,
                                        std::vector<TwoViewGeometry>* failed = nullptr);

}  // namespace evortho
