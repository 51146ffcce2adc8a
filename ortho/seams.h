// Seamline refinement on a low-resolution copy of the mosaic grid.
//
// Every coarse cell starts with the frame of best view score (most nadir,
// nearest frame centre); the seams are then moved, inside a corridor around
// the score's seams, to where they are least visible. Energy over 4-neighbour
// cells p, q with different sources a, b (Kwatra, Schoedl, Essa, Turk, Bobick,
// "Graphcut Textures", SIGGRAPH 2003, eq. 1, plus a contrast term so that
// seams avoid edges even where the frames agree):
//   w(p, q) = |C_a(p) - C_b(p)| + |C_a(q) - C_b(q)|
//             + contrast_weight * mean_s |C_s(p) - C_s(q)| + length_cost
//             + mover_cost if |C_a - C_b| > mover_levels at p or q
// (|.| = L2 norm over the channels, 8-bit levels). It is minimised by
// alpha-beta swap moves (Boykov, Veksler, Zabih, "Fast Approximate Energy
// Minimization via Graph Cuts", IEEE PAMI 23(11), 2001) over adjacent frame
// pairs, each an s-t min cut (Dinic max-flow, see seams.cc for why not
// OpenCV's GCGraph). Unlike OpenCV's pairwise GraphCutSeamFinder the labels
// stay one global map (a cell is never left without a frame), a move only
// touches the cells both frames may take, and the energy has the contrast term.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace evortho {

enum class SeamMode { kScore, kGraphCut };

std::string SeamModeName(SeamMode mode);
// "score" or "graphcut"; throws evortho::Error otherwise.
SeamMode SeamModeFromName(const std::string& name);

struct SeamOptions {
  // kScore: seams are the view score's boundaries (no refinement).
  // kGraphCut: refined on the coarse grid as described above.
  SeamMode mode = SeamMode::kGraphCut;
  // Half-width (ground m) of the corridor around the score's seams: a frame
  // may take a cell only if it sees it and its score region is this close.
  double corridor_m = 5.0;
  // Coarse cell size (ground m), rounded to a whole number of output
  // pixels (>= 1). Roads and roofs are metres wide; ~16 cells across the
  // corridor keep every swap move small.
  double cell_m = 0.3;
  // Coarse cell size (output px) overriding cell_m when > 0. Either way the
  // cell grows until the whole mosaic has at most max_cells coarse cells.
  int cell_px = 0;
  // Upper bound on the coarse cells (memory: ~20 bytes per cell and frame
  // inside the corridors).
  int max_cells = 1000000;
  // Weight of the local contrast across a cut (see the energy above).
  double contrast_weight = 1.0;
  // Cost per cut edge (levels): the shortest seam wins in flat areas.
  double length_cost = 2.0;
  // Cost (levels) of a side of a cut that the other frame does not see.
  double unseen_cost = 500.0;
  // Colour distance (levels) beyond which the two frames disagree at a cell
  // (a moving car, ortho/movers.h), and the extra cost of cutting there.
  // Off by default: the static simulated survey has such cells too (its
  // seams moved, docs/ortho.md), and the pixel pass of ortho/movers.h keeps
  // seams off the movers without it.
  double mover_levels = 40.0;
  double mover_cost = 0.0;
  // Sweeps over the adjacent frame pairs (stops early when nothing moves).
  int max_sweeps = 2;

  bool Check(std::string* error) const;
};

struct SeamSummary {
  std::string mode = "score";
  int cell_px = 0;            // coarse cell (output px)
  int width = 0, height = 0;  // coarse grid
  int num_layers = 0;         // frames on the coarse grid
  int num_moves = 0;          // swap moves solved (pairs x sweeps)
  int num_sweeps = 0;
  int64_t num_cells_changed = 0;  // coarse cells whose frame changed
  int64_t num_seam_edges_before = 0, num_seam_edges_after = 0;
  double energy_before = 0;  // sum of w over the seams (score labels)
  double energy_after = 0;   // same after refinement
  double seconds = 0;
};

// One frame on the coarse grid.
struct SeamLayer {
  cv::Rect roi;     // coarse cells covered by the arrays below
  cv::Mat colour;   // CV_32FC1 or CV_32FC3 (gains applied)
  cv::Mat valid;    // CV_8U: the frame sees the cell
  cv::Mat allowed;  // CV_8U: the frame may take the cell (subset of valid)
};

// Cells of `roi` where layer k may take a label: `valid` (roi-sized) and
// within radius_cells (Euclidean) of its cells in `labels` (CV_32S grid).
cv::Mat CorridorMask(const cv::Mat& labels, int k, const cv::Rect& roi, const cv::Mat& valid,
                     int radius_cells);

// Refines `labels` (CV_32S coarse grid, layer index or -1 = no frame; in:
// the score labels, each allowed for its layer) by swap moves. Deterministic
// (fixed pair order, sequential). Labels only change to an allowed layer.
SeamSummary RefineSeamLabels(const SeamOptions& options, const std::vector<SeamLayer>& layers,
                             cv::Mat* labels);

// Energy of a label map (sum of w over all 4-neighbour pairs with different
// labels, both >= 0); `num_edges` gets the number of such pairs.
double SeamEnergy(const SeamOptions& options, const std::vector<SeamLayer>& layers,
                  const cv::Mat& labels, int64_t* num_edges = nullptr);

}  // namespace evortho
