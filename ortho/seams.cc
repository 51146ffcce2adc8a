// Seamline refinement (see seams.h for the energy and the papers).
#include "ortho/seams.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <mutex>
#include <opencv2/imgproc.hpp>
#include <set>
#include <utility>
#include <vector>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"

namespace evortho {

std::string SeamModeName(SeamMode mode) {
  return mode == SeamMode::kGraphCut ? "graphcut" : "score";
}

SeamMode SeamModeFromName(const std::string& name) {
  if (name == "graphcut") return SeamMode::kGraphCut;
  if (name == "score") return SeamMode::kScore;
  throw Error("unknown seam mode '" + name + "' (score or graphcut)", "", "seams");
}

bool SeamOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "seams: " + m;
    return false;
  };
  if (!(corridor_m >= 0) || !std::isfinite(corridor_m)) return fail("corridor_m must be >= 0");
  if (!(cell_m > 0) || !std::isfinite(cell_m)) return fail("cell_m must be > 0");
  if (cell_px < 0 || cell_px > 1024) return fail("cell_px must be in [0, 1024]");
  if (max_cells < 10000 || max_cells > 4000000) return fail("max_cells must be in [1e4, 4e6]");
  if (!(contrast_weight >= 0) || !std::isfinite(contrast_weight))
    return fail("contrast_weight must be >= 0");
  if (!(length_cost >= 0) || !std::isfinite(length_cost)) return fail("length_cost must be >= 0");
  if (!(unseen_cost >= 0) || !std::isfinite(unseen_cost)) return fail("unseen_cost must be >= 0");
  if (!(mover_levels > 0)) return fail("mover_levels must be > 0");
  if (!(mover_cost >= 0) || !std::isfinite(mover_cost)) return fail("mover_cost must be >= 0");
  if (max_sweeps < 1 || max_sweeps > 100) return fail("max_sweeps must be in [1, 100]");
  return true;
}

namespace {

// Colour of layer k at grid cell (r, c); nullptr where it does not see it.
inline const float* ColourAt(const SeamLayer& l, int r, int c) {
  const int lr = r - l.roi.y, lc = c - l.roi.x;
  if (lr < 0 || lc < 0 || lr >= l.roi.height || lc >= l.roi.width) return nullptr;
  if (!l.valid.at<uchar>(lr, lc)) return nullptr;
  return l.colour.ptr<float>(lr) + lc * l.colour.channels();
}

inline bool AllowedAt(const SeamLayer& l, int r, int c) {
  const int lr = r - l.roi.y, lc = c - l.roi.x;
  if (lr < 0 || lc < 0 || lr >= l.roi.height || lc >= l.roi.width) return false;
  return l.allowed.at<uchar>(lr, lc) != 0;
}

inline double Dist(const float* a, const float* b, int ch) {
  double s = 0;
  for (int i = 0; i < ch; ++i) {
    const double d = a[i] - b[i];
    s += d * d;
  }
  return std::sqrt(s);
}

// Cost of a cut between cell p (source a) and its neighbour q (source b).
double EdgeCost(const SeamOptions& o, const std::vector<SeamLayer>& layers, int a, int b, int pr,
                int pc, int qr, int qc) {
  if (a == b || a < 0 || b < 0) return 0;
  const SeamLayer& la = layers[a];
  const SeamLayer& lb = layers[b];
  const int ch = la.colour.channels();
  const float* ap = ColourAt(la, pr, pc);
  const float* aq = ColourAt(la, qr, qc);
  const float* bp = ColourAt(lb, pr, pc);
  const float* bq = ColourAt(lb, qr, qc);
  double w = o.length_cost;
  const double dp = (ap && bp) ? Dist(ap, bp, ch) : -1;
  const double dq = (aq && bq) ? Dist(aq, bq, ch) : -1;
  w += dp >= 0 ? dp : o.unseen_cost;
  w += dq >= 0 ? dq : o.unseen_cost;
  // The two frames disagree (a mover): the cut must not pass here.
  if (dp > o.mover_levels || dq > o.mover_levels) w += o.mover_cost;
  if (o.contrast_weight > 0) {
    double k = 0;
    int n = 0;
    if (ap && aq) k += Dist(ap, aq, ch), ++n;
    if (bp && bq) k += Dist(bp, bq, ch), ++n;
    if (n) w += o.contrast_weight * k / n;
  }
  return w;
}

// s-t max flow by Dinic's algorithm (blocking flows on BFS level graphs,
// iterative DFS); the min cut's source side is read off the residual graph.
// (OpenCV's cv::detail::GCGraph, used by GraphCutSeamFinder, was tried
// first: inSourceSegment() returns stale tree flags for vertices left free
// at termination, which gave non-minimal cuts on ties.)
class MaxFlow {
 public:
  explicit MaxFlow(int n) : n_(n), adj_(n + 2) {}
  int source() const { return n_; }
  int sink() const { return n_ + 1; }
  void AddEdge(int u, int v, double cap, double rev_cap) {
    adj_[u].push_back(static_cast<int>(e_.size()));
    e_.push_back({v, cap});
    adj_[v].push_back(static_cast<int>(e_.size()));
    e_.push_back({u, rev_cap});
  }
  double Run() {
    double total = 0;
    const int s = source(), t = sink();
    std::vector<int> it(adj_.size());
    std::vector<int> path;
    while (Bfs()) {
      std::fill(it.begin(), it.end(), 0);
      path.clear();
      int v = s;
      for (;;) {
        if (v == t) {
          double f = e_[path[0]].cap;
          for (int id : path) f = std::min(f, e_[id].cap);
          for (int id : path) {
            e_[id].cap -= f;
            e_[id ^ 1].cap += f;
          }
          total += f;
          size_t k = 0;  // back to the tail of the first saturated edge
          while (k < path.size() && e_[path[k]].cap > kEps) ++k;
          path.resize(k);
          v = k == 0 ? s : e_[path[k - 1]].to;
          continue;
        }
        bool advanced = false;
        for (; it[v] < static_cast<int>(adj_[v].size()); ++it[v]) {
          const int id = adj_[v][it[v]];
          const int u = e_[id].to;
          if (e_[id].cap > kEps && level_[u] == level_[v] + 1) {
            path.push_back(id);
            v = u;
            advanced = true;
            break;
          }
        }
        if (advanced) continue;
        if (v == s) break;
        level_[v] = -1;  // dead end for this phase
        const int id = path.back();
        path.pop_back();
        v = e_[id ^ 1].to;
        ++it[v];
      }
    }
    return total;
  }
  // Vertices reachable from the source in the residual graph (after Run).
  std::vector<char> SourceSide() const {
    std::vector<char> seen(adj_.size(), 0);
    std::vector<int> stack{source()};
    seen[source()] = 1;
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      for (int id : adj_[v])
        if (e_[id].cap > kEps && !seen[e_[id].to]) {
          seen[e_[id].to] = 1;
          stack.push_back(e_[id].to);
        }
    }
    return seen;
  }

 private:
  static constexpr double kEps = 1e-9;
  struct Edge {
    int to;
    double cap;
  };
  bool Bfs() {
    level_.assign(adj_.size(), -1);
    std::vector<int> queue{source()};
    level_[source()] = 0;
    for (size_t q = 0; q < queue.size(); ++q) {
      const int v = queue[q];
      for (int id : adj_[v])
        if (e_[id].cap > kEps && level_[e_[id].to] < 0) {
          level_[e_[id].to] = level_[v] + 1;
          queue.push_back(e_[id].to);
        }
    }
    return level_[sink()] >= 0;
  }
  int n_;
  std::vector<std::vector<int>> adj_;
  std::vector<Edge> e_;
  std::vector<int> level_;
};

constexpr int kDr[4] = {0, 1, 0, -1};
constexpr int kDc[4] = {1, 0, -1, 0};

// Adjacent label pairs (a < b) of the current map.
std::set<std::pair<int, int>> AdjacentPairs(const cv::Mat& labels) {
  std::set<std::pair<int, int>> pairs;
  for (int r = 0; r < labels.rows; ++r) {
    const int* l = labels.ptr<int>(r);
    const int* d = r + 1 < labels.rows ? labels.ptr<int>(r + 1) : nullptr;
    for (int c = 0; c < labels.cols; ++c) {
      if (l[c] < 0) continue;
      if (c + 1 < labels.cols && l[c + 1] >= 0 && l[c + 1] != l[c])
        pairs.emplace(std::min(l[c], l[c + 1]), std::max(l[c], l[c + 1]));
      if (d && d[c] >= 0 && d[c] != l[c]) pairs.emplace(std::min(l[c], d[c]), std::max(l[c], d[c]));
    }
  }
  return pairs;
}

// One alpha-beta swap between layers i and j: the cells labelled i or j that
// both may take are relabelled by an s-t min cut (source = i, sink = j).
// Returns the number of cells that changed.
int64_t SwapMove(const SeamOptions& o, const std::vector<SeamLayer>& layers, int i, int j,
                 cv::Mat* labels) {
  const cv::Rect box = (layers[i].roi | layers[j].roi) & cv::Rect(0, 0, labels->cols, labels->rows);
  cv::Mat index(box.size(), CV_32S, cv::Scalar(-1));
  std::vector<cv::Point> cells;  // grid coordinates of the free cells
  for (int r = box.y; r < box.y + box.height; ++r) {
    const int* l = labels->ptr<int>(r);
    for (int c = box.x; c < box.x + box.width; ++c) {
      if (l[c] != i && l[c] != j) continue;
      if (!AllowedAt(layers[i], r, c) || !AllowedAt(layers[j], r, c)) continue;
      index.at<int>(r - box.y, c - box.x) = static_cast<int>(cells.size());
      cells.emplace_back(c, r);
    }
  }
  if (cells.empty()) return 0;
  MaxFlow graph(static_cast<int>(cells.size()));
  double e_old = 0, e_const = 0;
  for (size_t v = 0; v < cells.size(); ++v) {
    const int r = cells[v].y, c = cells[v].x;
    const int cur = labels->at<int>(r, c);
    double cost_i = 0, cost_j = 0;
    for (int d = 0; d < 4; ++d) {
      const int qr = r + kDr[d], qc = c + kDc[d];
      if (qr < 0 || qc < 0 || qr >= labels->rows || qc >= labels->cols) continue;
      const int ql = labels->at<int>(qr, qc);
      const bool in_box = box.contains(cv::Point(qc, qr));
      const int u = in_box ? index.at<int>(qr - box.y, qc - box.x) : -1;
      if (u >= 0) {
        // Free-free edge, added once (right and down neighbours).
        if (d < 2) {
          const double w = EdgeCost(o, layers, i, j, r, c, qr, qc);
          graph.AddEdge(static_cast<int>(v), u, w, w);
          if (ql != cur) e_old += w;
        }
        continue;
      }
      if (ql < 0) continue;  // no frame there: not a seam
      cost_i += EdgeCost(o, layers, i, ql, r, c, qr, qc);
      cost_j += EdgeCost(o, layers, j, ql, r, c, qr, qc);
    }
    e_old += cur == i ? cost_i : cost_j;
    // Source side = label i: the source link is cut when v takes j.
    const double m = std::min(cost_i, cost_j);
    e_const += m;
    if (cost_j > m) graph.AddEdge(graph.source(), static_cast<int>(v), cost_j - m, 0);
    if (cost_i > m) graph.AddEdge(static_cast<int>(v), graph.sink(), cost_i - m, 0);
  }
  const double e_new = e_const + graph.Run();
  // The current labelling is one of the cuts, so e_new <= e_old up to
  // rounding; apply only real improvements (no churn on ties).
  if (!(e_new < e_old - 1e-6 * std::max(1.0, e_old))) return 0;
  const std::vector<char> source_side = graph.SourceSide();
  int64_t changed = 0;
  for (size_t v = 0; v < cells.size(); ++v) {
    const int nl = source_side[v] ? i : j;
    int& l = labels->at<int>(cells[v].y, cells[v].x);
    if (l != nl) {
      l = nl;
      ++changed;
    }
  }
  return changed;
}

}  // namespace

cv::Mat CorridorMask(const cv::Mat& labels, int k, const cv::Rect& roi, const cv::Mat& valid,
                     int radius_cells) {
  // Labels of k can only be where k sees the ground, i.e. inside roi.
  cv::Mat own = labels(roi) == k;
  if (radius_cells > 0) {
    const cv::Mat disk = cv::getStructuringElement(
        cv::MORPH_ELLIPSE, cv::Size(2 * radius_cells + 1, 2 * radius_cells + 1));
    cv::dilate(own, own, disk, cv::Point(-1, -1), 1, cv::BORDER_CONSTANT, cv::Scalar(0));
  }
  return own & valid;
}

double SeamEnergy(const SeamOptions& options, const std::vector<SeamLayer>& layers,
                  const cv::Mat& labels, int64_t* num_edges) {
  double e = 0;
  int64_t n = 0;
  for (int r = 0; r < labels.rows; ++r)
    for (int c = 0; c < labels.cols; ++c) {
      const int a = labels.at<int>(r, c);
      if (a < 0) continue;
      for (int d = 0; d < 2; ++d) {
        const int qr = r + kDr[d], qc = c + kDc[d];
        if (qr >= labels.rows || qc >= labels.cols) continue;
        const int b = labels.at<int>(qr, qc);
        if (b < 0 || b == a) continue;
        e += EdgeCost(options, layers, a, b, r, c, qr, qc);
        ++n;
      }
    }
  if (num_edges) *num_edges = n;
  return e;
}

SeamSummary RefineSeamLabels(const SeamOptions& options, const std::vector<SeamLayer>& layers,
                             cv::Mat* labels) {
  std::string why;
  if (!options.Check(&why)) throw Error(why);
  EVORTHO_CHECK(labels && labels->type() == CV_32S);
  Timer timer;
  SeamSummary s;
  s.mode = SeamModeName(options.mode);
  s.width = labels->cols;
  s.height = labels->rows;
  s.num_layers = static_cast<int>(layers.size());
  int channels = -1;
  for (const auto& l : layers) {
    EVORTHO_CHECK(l.colour.size() == l.roi.size() && l.valid.size() == l.roi.size() &&
                  l.allowed.size() == l.roi.size());
    EVORTHO_CHECK(l.colour.depth() == CV_32F && l.valid.type() == CV_8U &&
                  l.allowed.type() == CV_8U);
    if (channels < 0) channels = l.colour.channels();
    EVORTHO_CHECK(l.colour.channels() == channels);
  }
  s.energy_before = SeamEnergy(options, layers, *labels, &s.num_seam_edges_before);
  if (options.mode == SeamMode::kGraphCut && layers.size() > 1) {
    cv::Mat initial = labels->clone();
    for (int sweep = 0; sweep < options.max_sweeps; ++sweep) {
      ++s.num_sweeps;
      int64_t changed = 0;
      for (const auto& [i, j] : AdjacentPairs(*labels)) {
        ThrowIfCancelled();
        changed += SwapMove(options, layers, i, j, labels);
        ++s.num_moves;
      }
      if (changed == 0) break;
    }
    s.num_cells_changed = cv::countNonZero(initial != *labels);
  }
  s.energy_after = SeamEnergy(options, layers, *labels, &s.num_seam_edges_after);
  s.seconds = timer.ElapsedSeconds();
  return s;
}

namespace ortho_internal {

CoarseSeamLabels ComputeSeamLabels(const OrthoGrid& grid, const Surface& surface,
                                   const std::vector<FrameInfo>& frames, const Scene& scene,
                                   int out_channels, const SeamOptions& options, int num_threads,
                                   SeamSummary* summary) {
  Timer timer;
  // Coarse copy of the grid: every F x F block of output cells is one cell.
  const double cells = static_cast<double>(grid.width) * grid.height;
  int F = options.cell_px;
  if (F <= 0) F = std::max(1, static_cast<int>(std::lround(options.cell_m / grid.res)));
  F = std::max(F, static_cast<int>(std::ceil(std::sqrt(cells / options.max_cells))));
  while (static_cast<double>((grid.width + F - 1) / F) * ((grid.height + F - 1) / F) >
         options.max_cells)
    ++F;
  const OrthoGrid cg = grid.Coarsened(F);
  const cv::Rect all(0, 0, cg.width, cg.height);
  cv::Mat x, y, z;
  GroundField(cg, surface, &x, &y, &z);
  const int n = static_cast<int>(frames.size());
  std::vector<cv::Rect> rois(n);
  for (int k = 0; k < n; ++k) {
    const FrameInfo& f = frames[k];
    rois[k] = cv::Rect(cv::Point(FloorDiv(f.px_min.x(), F), FloorDiv(f.px_min.y(), F)),
                       cv::Point(f.px_max.x() / F + 2, f.px_max.y() / F + 2)) &
              all;
  }

  // Pass 1 (geometry only): score labels, best score wins, ties to the lower
  // frame index, so the merge order of the threads does not matter.
  CoarseSeamLabels out;
  out.factor = F;
  out.labels = cv::Mat(all.size(), CV_32S, cv::Scalar(-1));
  cv::Mat best(all.size(), CV_32F, cv::Scalar(-1e30f));
  std::mutex merge;
#pragma omp parallel for schedule(dynamic, 1) num_threads(num_threads)
  for (int k = 0; k < n; ++k) {
    if (rois[k].area() <= 0) continue;
    cv::Mat mx, my, score;
    ProjectRegion(frames[k], x(rois[k]), y(rois[k]), z(rois[k]), 0, &mx, &my, &score);
    std::lock_guard<std::mutex> lock(merge);
    for (int r = 0; r < rois[k].height; ++r) {
      const float* s = score.ptr<float>(r);
      float* b = best.ptr<float>(rois[k].y + r) + rois[k].x;
      int* l = out.labels.ptr<int>(rois[k].y + r) + rois[k].x;
      for (int c = 0; c < rois[k].width; ++c) {
        if (s[c] <= -1e29f) continue;
        if (s[c] > b[c] || (s[c] == b[c] && (l[c] < 0 || k < l[c]))) {
          b[c] = s[c];
          l[c] = k;
        }
      }
    }
  }
  SeamSummary s;
  s.mode = SeamModeName(options.mode);
  if (options.mode == SeamMode::kGraphCut && n > 1) {
    // Pass 2: every frame decoded, downscaled to about the coarse cell and
    // sampled only over its corridor (plus one cell for the cut costs).
    const int radius = static_cast<int>(std::ceil(options.corridor_m / cg.res));
    std::vector<SeamLayer> layers(n);
    ProgressCounter progress("seams", n);
    std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1) num_threads(num_threads)
    for (int k = 0; k < n; ++k) {
      const ScopedSink in_worker(progress.sink());  // the call's sink (core/call_context.h)
      try {
        ThrowIfCancelled();
        progress.Step();
        if (rois[k].area() <= 0) continue;
        const FrameInfo& f = frames[k];
        cv::Mat mx, my, score;
        ProjectRegion(f, x(rois[k]), y(rois[k]), z(rois[k]), 0, &mx, &my, &score);
        const cv::Mat valid = mx >= 0.f;
        const cv::Mat allowed = CorridorMask(out.labels, k, rois[k], valid, radius);
        if (cv::countNonZero(allowed) == 0) continue;
        cv::Rect box = cv::boundingRect(allowed);
        box = cv::Rect(box.x - 1, box.y - 1, box.width + 2, box.height + 2) &
              cv::Rect(0, 0, rois[k].width, rois[k].height);
        const Image& im = scene.images[f.image_index];
        cv::Mat img = ConvertForMosaic(im.pixels.empty() ? ReadImage(im.path) : im.pixels,
                                       out_channels, im.path);
        const double gsd = GroundSampleDistance(*f.camera, im.cam_from_world, surface.plane()[0]);
        int sd = std::isfinite(gsd) ? static_cast<int>(cg.res / gsd) : 1;
        sd = std::clamp(sd, 1, std::max(1, std::min(img.cols, img.rows) / 8));
        if (sd > 1)
          cv::resize(img, img, cv::Size(img.cols / sd, img.rows / sd), 0, 0, cv::INTER_AREA);
        const float sx = static_cast<float>(img.cols) / f.camera->width;
        const float sy = static_cast<float>(img.rows) / f.camera->height;
        cv::Mat bx = (mx(box) + 0.5f) * sx - 0.5f;
        cv::Mat by = (my(box) + 0.5f) * sy - 0.5f;
        cv::Mat w;
        cv::remap(img, w, bx, by, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
        SeamLayer l;
        l.roi = cv::Rect(rois[k].x + box.x, rois[k].y + box.y, box.width, box.height);
        w.convertTo(l.colour, CV_32F, LevelsPerSampleValue(img.depth()));  // costs in levels
        if (f.gain != cv::Scalar::all(1.0)) cv::multiply(l.colour, f.gain, l.colour);
        l.valid = valid(box).clone();
        l.allowed = allowed(box).clone();
        layers[k] = std::move(l);
      } catch (...) {
#pragma omp critical(ortho_seams_failure)
        if (!failure) failure = std::current_exception();
      }
    }
    if (failure) std::rethrow_exception(failure);
    progress.Finish();
    // Frames without a corridor cell keep empty layers (never allowed).
    for (auto& l : layers)
      if (l.colour.empty()) {
        l.roi = cv::Rect(0, 0, 0, 0);
        l.colour = cv::Mat(0, 0, CV_MAKETYPE(CV_32F, out_channels));
        l.valid = l.allowed = cv::Mat(0, 0, CV_8U);
      }
    const cv::Mat score_labels = out.labels.clone();
    s = RefineSeamLabels(options, layers, &out.labels);
    // Only the moved cells and their neighbours override the pixel-exact
    // score labels (a fine score seam next to a moved cell would cut back
    // into what the refinement avoided); elsewhere the seam stays the score's.
    cv::Mat keep = out.labels == score_labels;
    cv::erode(keep, keep, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
    out.labels.setTo(-1, keep);
  }
  s.cell_px = F;
  s.width = cg.width;
  s.height = cg.height;
  s.seconds = timer.ElapsedSeconds();
  if (summary) *summary = s;
  return out;
}

}  // namespace ortho_internal
}  // namespace evortho
