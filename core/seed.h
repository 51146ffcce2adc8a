// Seeds for random choices, derived from the data they are made on: the
// result then depends neither on which thread makes the choice nor on what
// ran before in the process (same input -> same output for any --threads,
// run after run, and for the n-th build in one process).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include <opencv2/core.hpp>

namespace evortho {

constexpr uint64_t kFnvOffsetBasis = 14695981039346656037ull;

// FNV-1a over bytes, chained through `seed`.
inline uint64_t SeedFromBytes(const void* data, size_t size, uint64_t seed = kFnvOffsetBasis) {
  const auto* p = static_cast<const unsigned char*>(data);
  for (size_t i = 0; i < size; ++i) {
    seed ^= p[i];
    seed *= 1099511628211ull;
  }
  return seed;
}

inline uint64_t SeedFromString(const std::string& s, uint64_t seed = kFnvOffsetBasis) {
  return SeedFromBytes(s.data(), s.size(), seed);
}

// The bytes of a matrix (row by row: views need not be continuous).
inline uint64_t SeedFromMat(const cv::Mat& m, uint64_t seed = kFnvOffsetBasis) {
  const size_t row_bytes = m.cols * m.elemSize();
  for (int r = 0; r < m.rows; ++r) seed = SeedFromBytes(m.ptr(r), row_bytes, seed);
  return seed;
}

// Sets cv::theRNG() of the calling thread for one scope and restores it
// after. OpenCV's FLANN (randomised kd-trees, LSH tables) draws from this
// per-thread generator, whose state depends on whatever that thread did
// before. OpenCV 4.6's RANSAC/USAC estimators (findHomography,
// findFundamentalMat, findEssentialMat, estimateAffine*) seed their own
// generators and need no scope (tests/core/seed_test.cc checks both).
class ScopedCvRngSeed {
 public:
  explicit ScopedCvRngSeed(uint64_t seed) : saved_(cv::theRNG().state) {
    // RNG(0) would be remapped by OpenCV; keep the state non-zero.
    cv::theRNG().state = seed ? seed : 1;
  }
  ~ScopedCvRngSeed() { cv::theRNG().state = saved_; }
  ScopedCvRngSeed(const ScopedCvRngSeed&) = delete;
  ScopedCvRngSeed& operator=(const ScopedCvRngSeed&) = delete;

 private:
  uint64_t saved_;
};

}  // namespace evortho
