// Per-tile rendering: geometry -> view selection -> sampling -> compositing.
#include <algorithm>
#include <cmath>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "ortho/blend.h"
#include "ortho/movers.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {

TileRenderer::TileRenderer(const OrthoGrid& grid, const Surface& surface,
                           const std::vector<FrameInfo>& frames, ImageCache& cache,
                           const OrthoOptions& options, int out_channels)
    : grid_(grid),
      surface_(surface),
      frames_(frames),
      cache_(cache),
      options_(options),
      out_channels_(out_channels) {
  margin_ = BlendMargin(options.blend);
}

std::vector<int> TileRenderer::PruneCandidates(const std::vector<int>& candidates,
                                               const cv::Rect& region, const cv::Mat& x,
                                               const cv::Mat& y, const cv::Mat& z,
                                               int border) const {
  // Scores on a sparse sample grid (every kNodeStep px, plus the last
  // row/column). A frame can only win a cell if, at some sample where it
  // sees the ground, its score comes within kSlack of the lowest best score
  // of the 3x3 neighbouring samples (view scores change slowly: a 16 px step
  // moves them by ~1e-2 at usual GSDs). Exact labels are then computed only
  // for the survivors -- with 2 m frame spacing, 20+ frames touch a tile.
  if (candidates.size() <= 2) return candidates;
  constexpr float kSlack = 0.15f;
  const int s = OrthoGrid::kNodeStep;
  std::vector<int> cols, rows;
  for (int c = 0; c < region.width; c += s) cols.push_back(c);
  if (cols.back() != region.width - 1) cols.push_back(region.width - 1);
  for (int r = 0; r < region.height; r += s) rows.push_back(r);
  if (rows.back() != region.height - 1) rows.push_back(region.height - 1);
  const int nc = static_cast<int>(cols.size()), nr = static_cast<int>(rows.size());
  cv::Mat sx(nr, nc, CV_64F), sy(nr, nc, CV_64F), sz(nr, nc, CV_64F);
  for (int j = 0; j < nr; ++j)
    for (int i = 0; i < nc; ++i) {
      sx.at<double>(j, i) = x.at<double>(rows[j], cols[i]);
      sy.at<double>(j, i) = y.at<double>(rows[j], cols[i]);
      sz.at<double>(j, i) = z.at<double>(rows[j], cols[i]);
    }
  std::vector<cv::Mat> scores(candidates.size());
  cv::Mat best(nr, nc, CV_32F, cv::Scalar(-1e30f));
  for (size_t k = 0; k < candidates.size(); ++k) {
    cv::Mat mx, my;
    ProjectRegion(frames_[candidates[k]], sx, sy, sz, border, &mx, &my, &scores[k]);
    best = cv::max(best, scores[k]);
  }
  cv::Mat best_min;
  cv::erode(best, best_min, cv::Mat(), cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  std::vector<int> kept;
  for (size_t k = 0; k < candidates.size(); ++k) {
    bool keep = false;
    for (int j = 0; j < nr && !keep; ++j) {
      const float* sc = scores[k].ptr<float>(j);
      const float* bm = best_min.ptr<float>(j);
      for (int i = 0; i < nc; ++i)
        if (sc[i] > -1e29f && (bm[i] <= -1e29f || sc[i] > bm[i] - kSlack)) {
          keep = true;
          break;
        }
    }
    if (keep) kept.push_back(candidates[k]);
  }
  return kept;
}

TileRenderer::RegionPoints TileRenderer::SurfacePoints(const cv::Rect& region) const {
  RegionPoints p;
  p.region = region;
  p.border = options_.interpolation == OrthoInterpolation::kBicubic ? 1 : 0;
  cv::Mat& x = p.x;
  cv::Mat& y = p.y;
  cv::Mat& z = p.z;
  cv::Mat z_ref;
  grid_.EnuField(region, &x, &y, &z_ref);
  z.create(region.size(), CV_64F);
  for (int r = 0; r < region.height; ++r) {
    const double n = grid_.y0 - (region.y + r + 0.5) * grid_.res;
    const double* px = x.ptr<double>(r);
    const double* py = y.ptr<double>(r);
    const double* pzr = z_ref.ptr<double>(r);
    double* pz = z.ptr<double>(r);
    for (int c = 0; c < region.width; ++c) {
      const double e = grid_.x0 + (region.x + c + 0.5) * grid_.res;
      pz[c] = surface_.Up(e, n, px[c], py[c], pzr[c], grid_.h_ref);
    }
  }
  return p;
}

void TileRenderer::Project(int fi, const RegionPoints& p, cv::Mat* map_x, cv::Mat* map_y,
                           cv::Mat* score, cv::Mat* gsd_m) const {
  if (surface_.is_dsm())
    ProjectRegion(frames_[fi], p.x, p.y, p.z, p.border, map_x, map_y, score, gsd_m);
  else
    ProjectRegionSmooth(frames_[fi], p.region, p.x, p.y, p.z, p.border, map_x, map_y, score, gsd_m);
}

std::vector<int> TileRenderer::AddSeamFrames(std::vector<int> candidates,
                                             const cv::Rect& region) const {
  // Frames of the coarse seam labels over the region may win cells the
  // score would not give them: keep them (sorted, as ties need the order).
  const int F = seams_->factor;
  const cv::Rect cr = cv::Rect(cv::Point(region.x / F, region.y / F),
                               cv::Point((region.x + region.width - 1) / F + 1,
                                         (region.y + region.height - 1) / F + 1)) &
                      cv::Rect(0, 0, seams_->labels.cols, seams_->labels.rows);
  std::vector<char> use(frames_.size(), 0);
  for (int fi : candidates) use[fi] = 1;
  for (int r = cr.y; r < cr.y + cr.height; ++r) {
    const int* l = seams_->labels.ptr<int>(r);
    for (int c = cr.x; c < cr.x + cr.width; ++c)
      if (l[c] >= 0 && frames_[l[c]].Touches(region)) use[l[c]] = 1;
  }
  candidates.clear();
  for (int fi = 0; fi < static_cast<int>(frames_.size()); ++fi)
    if (use[fi]) candidates.push_back(fi);
  return candidates;
}

std::vector<TileRenderer::View> TileRenderer::LabelByScore(const std::vector<int>& candidates,
                                                           const RegionPoints& p,
                                                           cv::Mat* label_out) const {
  const cv::Rect& region = p.region;
  cv::Mat& label = *label_out;
  std::vector<View> views;
  cv::Mat best(region.size(), CV_32F, cv::Scalar(-1e30f));
  label = cv::Mat(region.size(), CV_32S, cv::Scalar(-1));
  for (int fi : candidates) {
    View v;
    v.frame = fi;
    cv::Mat map_x, map_y, score;
    Project(fi, p, &map_x, &map_y, &score);
    const int k = static_cast<int>(views.size());
    bool any = false;
    for (int r = 0; r < region.height; ++r) {
      const float* s = score.ptr<float>(r);
      float* b = best.ptr<float>(r);
      int* l = label.ptr<int>(r);
      for (int c = 0; c < region.width; ++c) {
        if (s[c] <= -1e29f) continue;
        any = true;
        if (s[c] > b[c]) {  // ties keep the earlier frame: deterministic
          b[c] = s[c];
          l[c] = k;
        }
      }
    }
    if (any) {
      v.seen = map_x >= 0.f;
      views.push_back(std::move(v));
    }
  }
  return views;
}

void TileRenderer::ApplySeamLabels(const cv::Rect& region, const std::vector<View>& views,
                                   cv::Mat* label_io) const {
  cv::Mat& label = *label_io;
  // The coarse label's frame wherever it sees the cell (nearest coarse
  // cell, fixed on the global grid), else the best score.
  const int F = seams_->factor;
  std::vector<int> view_of(frames_.size(), -1);
  for (int k = 0; k < static_cast<int>(views.size()); ++k) view_of[views[k].frame] = k;
  for (int r = 0; r < region.height; ++r) {
    const int* cl = seams_->labels.ptr<int>((region.y + r) / F);
    int* l = label.ptr<int>(r);
    for (int c = 0; c < region.width; ++c) {
      const int f = cl[(region.x + c) / F];
      if (f < 0) continue;
      const int k = view_of[f];
      if (k >= 0 && k != l[c] && views[k].seen.at<uchar>(r, c)) l[c] = k;
    }
  }
}

cv::Mat TileRenderer::SampleAndBlend(const RegionPoints& p, const std::vector<View>& views,
                                     cv::Mat* label_io, cv::Mat* source_gsd) const {
  const cv::Rect& region = p.region;
  cv::Mat& label = *label_io;
  const int interp =
      options_.interpolation == OrthoInterpolation::kBicubic ? cv::INTER_CUBIC : cv::INTER_LINEAR;
  const int ftype = CV_MAKETYPE(CV_32F, out_channels_);
  std::vector<cv::Mat> images, seen_masks, gsds;
  // label (view index) -> index into images (the views labelled somewhere).
  std::vector<int> image_of(views.size(), -1);
  if (source_gsd) *source_gsd = cv::Mat(region.size(), CV_32F, cv::Scalar(0));
  for (int k = 0; k < static_cast<int>(views.size()); ++k) {
    if (cv::countNonZero(label == k) == 0) continue;
    std::shared_ptr<const cv::Mat> img = cache_.Get(views[k].frame);
    cv::Mat map_x, map_y, score, gsd;
    Project(views[k].frame, p, &map_x, &map_y, &score, source_gsd ? &gsd : nullptr);
    score.release();
    cv::Mat warped;
    cv::remap(*img, warped, map_x, map_y, interp, cv::BORDER_REPLICATE);
    cv::Mat wf;
    warped.convertTo(wf, CV_32F);
    const cv::Scalar& g = frames_[views[k].frame].gain;
    if (g != cv::Scalar::all(1.0)) cv::multiply(wf, g, wf);
    const FrameInfo& fk = frames_[views[k].frame];
    if (!fk.block_gains.empty())
      ApplyBlockGains(fk.block_gains, fk.camera->width, fk.camera->height, map_x, map_y, &wf);
    image_of[k] = static_cast<int>(images.size());
    images.push_back(wf);
    gsds.push_back(gsd);
    // Where this frame does not see the ground it is completed below.
    seen_masks.push_back(views[k].seen);
  }
  // Labels as image indices; movers take one agreeing frame, unblended.
  cv::Mat image_label(label.size(), CV_32S);
  for (int r = 0; r < label.rows; ++r) {
    const int* l = label.ptr<int>(r);
    int* o = image_label.ptr<int>(r);
    for (int c = 0; c < label.cols; ++c) o[c] = l[c] < 0 ? -1 : image_of[l[c]];
  }
  cv::Mat hard;  // empty: the pass is off and the labels stay as they are
  if (options_.movers.enabled) {
    const int blend_radius = options_.blend.mode == BlendMode::kMultiband
                                 ? (1 << options_.blend.levels)
                                 : static_cast<int>(std::ceil(3 * options_.blend.feather_px));
    hard = ResolveMovers(options_.movers, images, seen_masks, LevelsPerSampleValue(cache_.depth()),
                         grid_.res, blend_radius, &image_label);
    std::vector<int> view_of_image;
    for (int k = 0; k < static_cast<int>(views.size()); ++k)
      if (image_of[k] >= 0) view_of_image.push_back(k);
    for (int r = 0; r < label.rows; ++r) {
      const int* o = image_label.ptr<int>(r);
      int* l = label.ptr<int>(r);
      for (int c = 0; c < label.cols; ++c) l[c] = o[c] < 0 ? -1 : view_of_image[o[c]];
    }
  }
  cv::Mat colour(region.size(), ftype, cv::Scalar::all(0));
  std::vector<cv::Mat> masks;
  for (size_t i = 0; i < images.size(); ++i) {
    cv::Mat mask = image_label == static_cast<int>(i);
    images[i].copyTo(colour, mask);
    if (source_gsd) gsds[i].copyTo(*source_gsd, mask);
    masks.push_back(mask);
  }
  const cv::Mat covered_mask = label >= 0;
  cv::Mat result;
  if (options_.blend.mode == BlendMode::kNone || images.size() <= 1) {
    result = colour;
  } else {
    // Complete the composite beyond the coverage, then every frame image
    // beyond its own view with the composite (clean Laplacians at edges).
    FillInvalid(covered_mask, &colour);
    for (size_t k = 0; k < images.size(); ++k) {
      colour.copyTo(images[k], ~seen_masks[k]);
    }
    result = BlendImages(options_.blend, images, masks, colour);
    if (!hard.empty() && cv::countNonZero(hard)) colour.copyTo(result, hard);
  }
  return result;
}

// Steps: candidates -> ground points -> pruning (and seam frames) -> score
// labels -> seam labels -> sampling and blending -> alpha and labels.
cv::Mat TileRenderer::Render(const cv::Rect& tile, int64_t* covered, cv::Mat* labels,
                             int64_t* coarse_source) const {
  const cv::Rect region = cv::Rect(tile.x - margin_, tile.y - margin_, tile.width + 2 * margin_,
                                   tile.height + 2 * margin_) &
                          cv::Rect(0, 0, grid_.width, grid_.height);
  const cv::Rect inner(tile.x - region.x, tile.y - region.y, tile.width, tile.height);
  const int depth = cache_.depth();  // that of the frames: 8 or 16 bit
  const int out_type = CV_MAKETYPE(depth, out_channels_ + 1);
  *covered = 0;
  if (coarse_source) *coarse_source = 0;

  std::vector<int> candidates;
  for (int i = 0; i < static_cast<int>(frames_.size()); ++i)
    if (frames_[i].Touches(region)) candidates.push_back(i);
  if (labels) *labels = cv::Mat::zeros(tile.size(), CV_16U);
  if (candidates.empty()) return cv::Mat::zeros(tile.size(), out_type);

  // World point of every cell: ENU horizontal position, height from surface.
  const RegionPoints pts = SurfacePoints(region);

  // Projections and view scores; label = best-scoring frame per cell.
  // Only a 1-byte visibility mask is kept per candidate (a tile can have
  // 100+ candidates at coarse resolutions); the maps of the frames that end
  // up labelled are recomputed below, exactly as here.
  candidates = PruneCandidates(candidates, region, pts.x, pts.y, pts.z, pts.border);
  if (seams_) candidates = AddSeamFrames(std::move(candidates), region);
  cv::Mat label;
  const std::vector<View> views = LabelByScore(candidates, pts, &label);
  if (views.empty()) return cv::Mat::zeros(tile.size(), out_type);
  if (seams_) ApplySeamLabels(region, views, &label);

  // Sample the labelled frames; composite = label-selected values.
  cv::Mat source_gsd;
  const bool count_coarse = coarse_source && coarse_gsd_m_ > 0;
  const cv::Mat result = SampleAndBlend(pts, views, &label, count_coarse ? &source_gsd : nullptr);
  const cv::Mat covered_mask = label >= 0;
  if (count_coarse)
    *coarse_source = cv::countNonZero((source_gsd(inner) > coarse_gsd_m_) & covered_mask(inner));

  cv::Mat out_region;
  result.convertTo(out_region, depth);  // rounds and saturates
  const cv::Mat alpha = covered_mask(inner);
  *covered = cv::countNonZero(alpha);
  std::vector<cv::Mat> planes;
  cv::split(out_region(inner), planes);
  for (auto& p : planes) p.setTo(0, ~alpha);
  // Opaque = the largest sample value (TIFF ExtraSamples, GDAL's alpha).
  cv::Mat alpha_out;
  alpha.convertTo(alpha_out, depth, depth == CV_16U ? 257.0 : 1.0);
  planes.push_back(alpha_out);
  cv::Mat out;
  cv::merge(planes, out);
  if (labels) {
    labels->create(tile.size(), CV_16U);
    for (int r = 0; r < tile.height; ++r) {
      const int* l = label.ptr<int>(inner.y + r) + inner.x;
      uint16_t* o = labels->ptr<uint16_t>(r);
      for (int c = 0; c < tile.width; ++c)
        o[c] = l[c] < 0 ? 0
                        : static_cast<uint16_t>(
                              std::min(frames_[views[l[c]].frame].image_index + 1, 65535));
    }
  }
  return out;
}

}  // namespace evortho::ortho_internal
