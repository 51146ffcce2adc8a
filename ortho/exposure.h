// Exposure compensation: one gain per frame and channel, solved by linear
// least squares over the frames' overlaps, following the gain model of
// Brown & Lowe, "Automatic Panoramic Image Stitching using Invariant
// Features", IJCV 74(1), 2007, section 6:
//   e = 1/2 sum_ij N_ij ((g_i I_ij - g_j I_ji)^2 / sigma_n^2
//                        + (1 - g_i)^2 / sigma_g^2)
// where I_ij is the mean of frame i over its overlap with frame j and N_ij
// the overlap size. Only overlap sums are needed, so the statistics are
// collected on a low-resolution copy of the mosaic grid (streaming-friendly).
//
// Block mode (spatially varying gains: vignetting, the arbitrary and uneven
// intensity scale of event-reconstructed frames) in the spirit of OpenCV's
// detail::BlocksGainCompensator (Uyttendaele, Eden, Szeliski, "Eliminating
// ghosting and exposure artifacts in image mosaics", CVPR 2001, sec. 4), but
// solved as one least-squares field: after the per-frame gains, each frame
// gets a B x B lattice of relative gains h at its block centres, applied by
// bilinear interpolation at every pixel's frame coordinates. The overlap of
// frames i, j is binned by the bilinear patch (cell between 4 lattice nodes)
// a coarse cell falls in, in each frame; a bin keeps its cell count n, its
// mean values and the value-weighted mean lattice position u of each frame,
// so that sum_c I(c) h(u_c) = h(u) sum_c I(c) holds exactly for a field
// affine inside the patch. Energy, per channel:
//   e = sum_bins n (g_i I_i h_i(u_i) - g_j I_j h_j(u_j))^2 / sigma_n^2
//     + sum_k sum_nodes D_k (1 - h)^2 / sigma_b^2
//     + lambda sum_k sum_neighbour nodes D_k (I_k / sigma_n)^2 (h - h')^2
//     + 10 sum_k N_k (I_k / sigma_n)^2 (mean_nodes(h) - 1)^2
// with N_k the overlap cells of frame k (over all its pairs), D_k = N_k /
// B^2 and I_k its mean value: the smoothness lambda is relative to the data
// term, so blocks without overlap follow their neighbours whatever the
// intensity scale. The last term leaves the frame's level to its per-frame
// gain: a gradient shared by the frames of a flight line is removed inside
// each frame instead of building up into a world-fixed ramp along the line
// (overlaps cannot see such a field; it looks like scene illumination).
#pragma once

#include <string>
#include <vector>

#include <opencv2/core.hpp>

namespace evortho {

// kFrame: one gain per frame and channel. kBlock: per-frame gains, then a
// smooth field of block gains relative to them (see above).
enum class ExposureMode { kFrame, kBlock };

std::string ExposureModeName(ExposureMode mode);
// "frame" or "block"; throws evortho::Error otherwise.
ExposureMode ExposureModeFromName(const std::string& name);

struct ExposureOptions {
  // Solve and apply gains.
  bool enabled = true;
  // Per-frame gains only, or per-frame and block gains.
  ExposureMode mode = ExposureMode::kFrame;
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
  // Block mode: gain lattice nodes per frame along each image axis (the
  // centres of a blocks_per_side x blocks_per_side division of the image),
  // in [2, 16] (the bin table of a frame pair has (B + 1)^4 entries).
  int blocks_per_side = 8;
  // Block mode: weight lambda of the squared gain difference between
  // neighbouring nodes of a frame, relative to the data term of one node's
  // overlap (dimensionless; larger = smoother field).
  double block_smoothness = 0.1;
  // Block mode: prior standard deviation sigma_b of a relative block gain
  // around 1. The frame's level is held by the mean term above; this keeps
  // nodes with little or inconsistent overlap (misregistration, event
  // frames) near 1.
  double block_sigma_g = 0.5;

  bool Check(std::string* error) const;
};

// Sums over the overlap of frames i < j (cells valid in both).
struct OverlapStats {
  int i = 0;
  int j = 0;
  double n = 0;      // number of cells
  cv::Scalar sum_i;  // sum of frame i's values per channel
  cv::Scalar sum_j;  // sum of frame j's values per channel
};

// One bin of the overlap of frames i < j (block mode): the cells that fall
// in one bilinear patch of each frame's gain lattice.
struct BlockOverlapStats {
  int i = 0;
  int j = 0;
  double n = 0;       // number of cells
  cv::Scalar mean_i;  // mean of frame i's values per channel
  cv::Scalar mean_j;
  // Value-weighted mean lattice coordinates (node k at coordinate k) of the
  // cells in frame i and j, per channel.
  cv::Scalar gx_i, gy_i, gx_j, gy_j;
};

struct ExposureSummary {
  std::vector<cv::Scalar> gains;      // per frame, per channel
  int num_overlaps = 0;               // pairs used
  double rms_step_before = 0;         // RMS of I_ij - I_ji over pairs (levels)
  double rms_step_after = 0;          // same with gains applied
  double gain_min = 1, gain_max = 1;  // over frames and channels
  // Block mode (else "frame" and the rest zero / empty).
  std::string mode = "frame";
  int blocks_per_side = 0;
  // Per frame: blocks_per_side^2 lattice of gains relative to gains[k],
  // CV_32FC(channels) (row = y); empty for a frame without bins.
  std::vector<cv::Mat> block_gains;
  int num_block_bins = 0;     // bins used
  double block_gain_min = 1;  // relative block gains, all channels
  double block_gain_max = 1;
  double block_rms_before = 0;  // cell-weighted RMS step over the bins
  double block_rms_after = 0;   // with per-frame gains / with block gains
  int block_iterations = 0;     // conjugate-gradient iterations (largest channel)
  double seconds = 0;           // whole exposure pass (set by the caller)
};

// Solves the per-channel gains of `num_frames` frames with `channels`
// channels from their overlap statistics.
ExposureSummary SolveGains(const ExposureOptions& options, int num_frames, int channels,
                           const std::vector<OverlapStats>& overlaps);

// Block mode: solves the relative block gains of `summary` (whose `gains`
// are the per-frame gains from SolveGains) from the bins; fills the block
// fields of `summary`.
void SolveBlockGains(const ExposureOptions& options, int num_frames, int channels,
                     const std::vector<BlockOverlapStats>& bins, ExposureSummary* summary);

// Lattice coordinate of a frame pixel coordinate (0 = first block centre):
// (x + 0.5) * blocks / size - 0.5.
inline double LatticeCoordinate(double x, int size_px, int blocks) {
  return (x + 0.5) * blocks / size_px - 0.5;
}

// Bilinear interpolation of lattice `block_gains` (CV_32FC(n)) channel `ch`
// at lattice coordinates (gx, gy), clamped to the border nodes.
double BlockGainAt(const cv::Mat& block_gains, double gx, double gy, int ch);

// Multiplies `values` (CV_32FC(n), n = block_gains channels) by the block
// gain field at the frame pixel coordinates (map_x, map_y; CV_32F, same
// size) of a width x height frame. Cells with map_x < 0 are left alone.
void ApplyBlockGains(const cv::Mat& block_gains, int width, int height, const cv::Mat& map_x,
                     const cv::Mat& map_y, cv::Mat* values);

}  // namespace evortho
