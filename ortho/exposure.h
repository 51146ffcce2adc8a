// Exposure compensation: one gain per frame and channel, solved by linear
// least squares over the frames' overlaps, following the gain model of
// Brown & Lowe, "Automatic Panoramic Image Stitching using Invariant
// Features", IJCV 74(1), 2007, section 6:
//   e = 1/2 sum_ij N_ij ((g_i I_ij - g_j I_ji)^2 / sigma_n^2
//                        + (1 - g_i)^2 / sigma_g^2)
// where I_ij is the mean of frame i over its overlap with frame j and N_ij
// the overlap size. Only overlap sums are needed, so the statistics are
// collected on a low-resolution copy of the mosaic grid (streaming-friendly).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

struct ExposureOptions {
  // Solve and apply gains.
  bool enabled = true;
  // Intensity noise (8-bit levels) of the overlap means.
  double sigma_n = 10.0;
  // Prior standard deviation of a gain around 1 (keeps the mean exposure).
  double sigma_g = 0.5;
  // Upper bound on the cells of the low-resolution overlap grid.
  int max_cells = 400000;
  // Overlaps smaller than this many low-resolution cells are ignored.
  int min_overlap_cells = 16;
  // Gains are clamped to [1 / max_gain, max_gain].
  double max_gain = 8.0;

  bool Check(std::string* error) const;
};

// Sums over the overlap of frames i < j (cells valid in both).
struct OverlapStats {
  int i = 0;
  int j = 0;
  double n = 0;        // number of cells
  cv::Scalar sum_i;    // sum of frame i's values per channel
  cv::Scalar sum_j;    // sum of frame j's values per channel
};

struct ExposureSummary {
  std::vector<cv::Scalar> gains;  // per frame, per channel
  int num_overlaps = 0;           // pairs used
  double rms_step_before = 0;     // RMS of I_ij - I_ji over pairs (levels)
  double rms_step_after = 0;      // same with gains applied
};

// Solves the per-channel gains of `num_frames` frames with `channels`
// channels from their overlap statistics.
ExposureSummary SolveGains(const ExposureOptions& options, int num_frames,
                           int channels,
                           const std::vector<OverlapStats>& overlaps);

}  // namespace evortho
