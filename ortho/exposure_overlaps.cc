// BuildOrthomosaic step 4: exposure gains from the overlaps of the frames on
// a coarse copy of the output grid (ortho/ortho_internal.h).
#include <omp.h>

#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {
namespace {

// One frame sampled on the coarse grid.
struct Low {
  cv::Rect roi;
  cv::Mat values;  // CV_32FC(out_channels)
  cv::Mat valid;   // CV_8U
  cv::Mat gx, gy;  // CV_32F lattice coordinates in the frame (block mode)
};

// Every frame sampled on the coarse grid `cg` (cells of F x F output
// cells; x, y, z its ground points), downscaled first to about the cell
// size; with `bins`, also its lattice coordinates.
std::vector<Low> SampleFramesCoarse(const OrthoGrid& cg, int F, const cv::Mat& x, const cv::Mat& y,
                                    const cv::Mat& z, const Surface& surface,
                                    const std::vector<FrameInfo>& frames, const Scene& scene,
                                    int out_channels, const ExposureOptions& options,
                                    int num_threads, bool bins) {
  const cv::Rect all(0, 0, cg.width, cg.height);
  const int B = options.blocks_per_side;
  std::vector<Low> low(frames.size());
  ProgressCounter progress("exposure", static_cast<int64_t>(frames.size()));
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 1) num_threads(num_threads)
  for (int k = 0; k < static_cast<int>(frames.size()); ++k) {
    try {
      const FrameInfo& f = frames[k];
      const cv::Rect roi = cv::Rect(cv::Point(FloorDiv(f.px_min.x(), F), FloorDiv(f.px_min.y(), F)),
                                    cv::Point(f.px_max.x() / F + 2, f.px_max.y() / F + 2)) &
                           all;
      if (roi.area() <= 0) continue;
      const Image& im = scene.images[f.image_index];
      cv::Mat img = ConvertForMosaic(im.pixels.empty() ? ReadImage(im.path) : im.pixels,
                                     out_channels, im.path);
      // Downscale to about the coarse cell size before sampling (anti-alias).
      const double gsd = GroundSampleDistance(*f.camera, scene.images[f.image_index].cam_from_world,
                                              surface.plane()[0]);
      int s = std::isfinite(gsd) ? static_cast<int>(cg.res / gsd) : 1;
      s = std::clamp(s, 1, std::max(1, std::min(img.cols, img.rows) / 8));
      if (s > 1) cv::resize(img, img, cv::Size(img.cols / s, img.rows / s), 0, 0, cv::INTER_AREA);
      cv::Mat mx, my, score;
      ProjectRegion(f, x(roi), y(roi), z(roi), 0, &mx, &my, &score);
      Low l;
      l.roi = roi;
      l.valid = mx >= 0.f;
      if (bins) {
        // (x + 0.5) * B / size - 0.5, as LatticeCoordinate.
        const double kx = static_cast<double>(B) / f.camera->width;
        const double ky = static_cast<double>(B) / f.camera->height;
        mx.convertTo(l.gx, CV_32F, kx, 0.5 * kx - 0.5);
        my.convertTo(l.gy, CV_32F, ky, 0.5 * ky - 0.5);
      }
      const float sx = static_cast<float>(img.cols) / f.camera->width;
      const float sy = static_cast<float>(img.rows) / f.camera->height;
      mx = (mx + 0.5f) * sx - 0.5f;
      my = (my + 0.5f) * sy - 0.5f;
      cv::Mat w;
      cv::remap(img, w, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      // In 8-bit levels whatever the depth: sigma_n's unit (gains are ratios).
      w.convertTo(l.values, CV_32F, LevelsPerSampleValue(img.depth()));
      low[k] = std::move(l);
      progress.Step();
    } catch (...) {
#pragma omp critical(ortho_exposure_failure)
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  progress.Finish();
  return low;
}

// Value sums over the common valid cells of every pair of sampled frames
// with at least options.min_overlap_cells of them.
std::vector<OverlapStats> PairOverlaps(const std::vector<Low>& low,
                                       const ExposureOptions& options) {
  std::vector<OverlapStats> out;
  for (int i = 0; i < static_cast<int>(low.size()); ++i) {
    if (low[i].values.empty()) continue;
    for (int j = i + 1; j < static_cast<int>(low.size()); ++j) {
      if (low[j].values.empty()) continue;
      const cv::Rect r = low[i].roi & low[j].roi;
      if (r.area() <= 0) continue;
      const cv::Rect ri = r - low[i].roi.tl(), rj = r - low[j].roi.tl();
      const cv::Mat both = low[i].valid(ri) & low[j].valid(rj);
      const int n = cv::countNonZero(both);
      if (n < options.min_overlap_cells) continue;
      OverlapStats o;
      o.i = i;
      o.j = j;
      o.n = n;
      o.sum_i = cv::mean(low[i].values(ri), both) * n;
      o.sum_j = cv::mean(low[j].values(rj), both) * n;
      out.push_back(o);
    }
  }
  return out;
}

// Block bins of every pair used: cells binned by the bilinear patch of
// each frame's lattice (patch p covers lattice coordinates [p-1, p)).
std::vector<BlockOverlapStats> BinBlockOverlaps(const std::vector<Low>& low,
                                                const std::vector<OverlapStats>& out,
                                                int out_channels, const ExposureOptions& options,
                                                int num_threads) {
  const int B = options.blocks_per_side;
  const int P = B + 1;
  const int nc = out_channels;
  struct Acc {
    double n = 0;
    double si[4], sj[4];                            // value sums
    double xi[4], yi[4], xj[4], yj[4];              // value-weighted coordinate sums
    double ux_i = 0, uy_i = 0, ux_j = 0, uy_j = 0;  // unweighted
  };
  std::vector<std::vector<BlockOverlapStats>> per_pair(out.size());
  auto patch = [&](float g) { return std::clamp(static_cast<int>(std::floor(g)) + 1, 0, B); };
#pragma omp parallel num_threads(num_threads)
  {
    std::vector<Acc> table(static_cast<size_t>(P) * P * P * P);
    std::vector<int> touched;
#pragma omp for schedule(dynamic, 4)
    for (int p = 0; p < static_cast<int>(out.size()); ++p) {
      const Low& li = low[out[p].i];
      const Low& lj = low[out[p].j];
      const cv::Rect r = li.roi & lj.roi;
      const cv::Rect ri = r - li.roi.tl(), rj = r - lj.roi.tl();
      touched.clear();
      for (int y = 0; y < r.height; ++y) {
        const uchar* vi = li.valid.ptr<uchar>(ri.y + y) + ri.x;
        const uchar* vj = lj.valid.ptr<uchar>(rj.y + y) + rj.x;
        const float* xi = li.gx.ptr<float>(ri.y + y) + ri.x;
        const float* yi = li.gy.ptr<float>(ri.y + y) + ri.x;
        const float* xj = lj.gx.ptr<float>(rj.y + y) + rj.x;
        const float* yj = lj.gy.ptr<float>(rj.y + y) + rj.x;
        const float* ci = li.values.ptr<float>(ri.y + y) + ri.x * nc;
        const float* cj = lj.values.ptr<float>(rj.y + y) + rj.x * nc;
        for (int x = 0; x < r.width; ++x) {
          if (!vi[x] || !vj[x]) continue;
          const int bin =
              (patch(yi[x]) * P + patch(xi[x])) * P * P + patch(yj[x]) * P + patch(xj[x]);
          Acc& a = table[bin];
          if (a.n == 0) {
            a = Acc();
            for (int c = 0; c < 4; ++c)
              a.si[c] = a.sj[c] = a.xi[c] = a.yi[c] = a.xj[c] = a.yj[c] = 0;
            touched.push_back(bin);
          }
          a.n += 1;
          a.ux_i += xi[x];
          a.uy_i += yi[x];
          a.ux_j += xj[x];
          a.uy_j += yj[x];
          for (int c = 0; c < nc; ++c) {
            const double v = ci[x * nc + c], w = cj[x * nc + c];
            a.si[c] += v;
            a.sj[c] += w;
            a.xi[c] += v * xi[x];
            a.yi[c] += v * yi[x];
            a.xj[c] += w * xj[x];
            a.yj[c] += w * yj[x];
          }
        }
      }
      auto& dst = per_pair[p];
      dst.reserve(touched.size());
      for (int bin : touched) {
        Acc& a = table[bin];
        BlockOverlapStats b;
        b.i = out[p].i;
        b.j = out[p].j;
        b.n = a.n;
        for (int c = 0; c < nc; ++c) {
          b.mean_i[c] = a.si[c] / a.n;
          b.mean_j[c] = a.sj[c] / a.n;
          // A black bin carries no gain information; any position will do.
          b.gx_i[c] = a.si[c] > 0 ? a.xi[c] / a.si[c] : a.ux_i / a.n;
          b.gy_i[c] = a.si[c] > 0 ? a.yi[c] / a.si[c] : a.uy_i / a.n;
          b.gx_j[c] = a.sj[c] > 0 ? a.xj[c] / a.sj[c] : a.ux_j / a.n;
          b.gy_j[c] = a.sj[c] > 0 ? a.yj[c] / a.sj[c] : a.uy_j / a.n;
        }
        dst.push_back(b);
        a.n = 0;
      }
    }
  }
  std::vector<BlockOverlapStats> bins;
  for (auto& v : per_pair) bins.insert(bins.end(), v.begin(), v.end());
  return bins;
}

}  // namespace

std::vector<OverlapStats> CollectOverlaps(const OrthoGrid& grid, const Surface& surface,
                                          const std::vector<FrameInfo>& frames, const Scene& scene,
                                          int out_channels, const ExposureOptions& options,
                                          int num_threads, std::vector<BlockOverlapStats>* bins) {
  // Coarse copy of the output grid: every F x F block of cells is one cell.
  const double cells = static_cast<double>(grid.width) * grid.height;
  const int F = std::max(1, static_cast<int>(std::ceil(std::sqrt(cells / options.max_cells))));
  const OrthoGrid cg = grid.Coarsened(F);
  cv::Mat x, y, z;
  GroundField(cg, surface, &x, &y, &z);
  const std::vector<Low> low = SampleFramesCoarse(
      cg, F, x, y, z, surface, frames, scene, out_channels, options, num_threads, bins != nullptr);
  std::vector<OverlapStats> out = PairOverlaps(low, options);
  if (bins) *bins = BinBlockOverlaps(low, out, out_channels, options, num_threads);
  return out;
}

void BalanceExposure(const OrthoOptions& options, const OrthoGrid& grid, const Surface& surface,
                     const Scene& scene, int out_ch, int threads, std::vector<FrameInfo>* frames_io,
                     OrthoSummary* out) {
  std::vector<FrameInfo>& frames = *frames_io;
  OrthoSummary& summary = *out;
  Timer t_exp;
  const bool blocks = options.exposure.mode == ExposureMode::kBlock;
  std::vector<BlockOverlapStats> bins;
  const auto overlaps = CollectOverlaps(grid, surface, frames, scene, out_ch, options.exposure,
                                        threads, blocks ? &bins : nullptr);
  summary.exposure =
      SolveGains(options.exposure, static_cast<int>(frames.size()), out_ch, overlaps);
  for (size_t k = 0; k < frames.size(); ++k) frames[k].gain = summary.exposure.gains[k];
  LogInfo("exposure", Str() << summary.exposure.num_overlaps << " overlaps, gains "
                            << summary.exposure.gain_min << ".." << summary.exposure.gain_max
                            << ", overlap step rms " << summary.exposure.rms_step_before << " -> "
                            << summary.exposure.rms_step_after << " levels ("
                            << t_exp.ElapsedSeconds() << " s)");
  if (blocks) {
    // Relative block gains on top of the per-frame gains.
    SolveBlockGains(options.exposure, static_cast<int>(frames.size()), out_ch, bins,
                    &summary.exposure);
    for (size_t k = 0; k < frames.size(); ++k)
      frames[k].block_gains = summary.exposure.block_gains[k];
    const ExposureSummary& e = summary.exposure;
    LogInfo("exposure", Str() << "blocks " << e.blocks_per_side << "x" << e.blocks_per_side
                              << " per frame, " << e.num_block_bins << " overlap bins, relative "
                              << "block gains " << e.block_gain_min << ".." << e.block_gain_max
                              << ", bin step rms " << e.block_rms_before << " -> "
                              << e.block_rms_after << " levels, " << e.block_iterations
                              << " CG iterations (" << t_exp.ElapsedSeconds() << " s)");
  }
  summary.exposure.seconds = t_exp.ElapsedSeconds();
}

}  // namespace evortho::ortho_internal
