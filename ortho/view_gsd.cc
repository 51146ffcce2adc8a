// Resolution-aware view selection: options, the coarse GSD pass and its
// figures (ortho/view_gsd.h; the per-cell GSD is in ProjectRegion).
#include "ortho/view_gsd.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "core/logging.h"
#include "ortho/ortho_internal.h"

namespace evortho {

bool ViewGsdOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = "view_gsd: " + m;
    return false;
  };
  if (!(gsd_weight >= 0) || !std::isfinite(gsd_weight) || gsd_weight > 100)
    return fail("gsd_weight must be in [0, 100]");
  if (!std::isfinite(max_gsd_ratio) || !(max_gsd_ratio == 0 || max_gsd_ratio >= 1))
    return fail("max_gsd_ratio must be 0 (off) or >= 1");
  if (max_cells < 1000 || max_cells > 4000000) return fail("max_cells must be in [1e3, 4e6]");
  return true;
}

std::string ViewGsdSummary::BriefReport() const {
  Str s;
  s << "reference GSD " << reference_gsd_m << " m";
  if (cap_gsd_m > 0)
    s << ", cap " << max_gsd_ratio << "x = " << cap_gsd_m << " m removed " << removed_area_m2
      << " m2 (" << removed_percent << " % of " << seen_area_m2 << " m2 seen)";
  else
    s << ", no cap (" << seen_area_m2 << " m2 seen)";
  s << ", source GSD > " << kCoarseSourceRatio << "x: " << coarse_source_area_m2 << " m2 ("
    << coarse_source_percent << " % of the output)";
  return s;
}

namespace ortho_internal {

ViewGsdField MeasureViewGsd(const OrthoGrid& grid, const Surface& surface,
                            const std::vector<FrameInfo>& frames, int max_cells, int num_threads) {
  ViewGsdField out;
  int F = 1;
  while (static_cast<double>((grid.width + F - 1) / F) * ((grid.height + F - 1) / F) > max_cells)
    ++F;
  out.factor = F;
  const OrthoGrid cg = grid.Coarsened(F);
  cv::Mat x, y, z;
  GroundField(cg, surface, &x, &y, &z);
  const cv::Rect all(0, 0, cg.width, cg.height);
  out.min_gsd = cv::Mat(all.size(), CV_32F, cv::Scalar(0));
  std::mutex merge;
#pragma omp parallel for schedule(dynamic, 1) num_threads(num_threads)
  for (int k = 0; k < static_cast<int>(frames.size()); ++k) {
    FrameInfo f = frames[k];
    f.max_gsd_m = std::numeric_limits<double>::infinity();  // the sharpest view, uncapped
    const cv::Rect roi = cv::Rect(cv::Point(FloorDiv(f.px_min.x(), F), FloorDiv(f.px_min.y(), F)),
                                  cv::Point(f.px_max.x() / F + 2, f.px_max.y() / F + 2)) &
                         all;
    if (roi.area() <= 0) continue;
    cv::Mat mx, my, score, gsd;
    ProjectRegion(f, x(roi), y(roi), z(roi), 0, &mx, &my, &score, &gsd);
    std::lock_guard<std::mutex> lock(merge);
    for (int r = 0; r < roi.height; ++r) {
      const float* g = gsd.ptr<float>(r);
      const float* s = score.ptr<float>(r);
      float* m = out.min_gsd.ptr<float>(roi.y + r) + roi.x;
      for (int c = 0; c < roi.width; ++c)
        if (s[c] > -1e29f && g[c] > 0 && (m[c] == 0 || g[c] < m[c])) m[c] = g[c];
    }
  }
  return out;
}

double FrameCentreGsd(const FrameInfo& f, double plane_up_m) {
  const Camera& cam = *f.camera;
  const Eigen::Vector3d ray = f.R.transpose() * cam.CamFromImg(Eigen::Vector2d(cam.cx, cam.cy));
  if (!(ray.z() < -1e-6)) return std::numeric_limits<double>::quiet_NaN();
  const Eigen::Vector3d pw = f.center + (plane_up_m - f.center.z()) / ray.z() * ray;
  const Eigen::Vector3d pc = f.R * pw + f.t;
  if (!(pc.z() > 1e-6)) return std::numeric_limits<double>::quiet_NaN();
  return LocalGsd(f, pc);
}

void SummarizeViewGsd(const ViewGsdOptions& options, const OrthoGrid& grid,
                      const std::vector<FrameInfo>& frames, double plane_up_m,
                      const ViewGsdField& field, ViewGsdSummary* summary) {
  ViewGsdSummary& s = *summary;
  s.gsd_weight = options.gsd_weight;
  s.max_gsd_ratio = options.max_gsd_ratio;
  s.cell_m = grid.res * field.factor;
  // Reference: the median over the frames of the local GSD at the image
  // centre. (The area median of the sharpest view was tried first: a few
  // high or oblique frames covering most of the area then set it, and the
  // cap removed nothing.)
  std::vector<double> centre;
  for (const auto& f : frames) {
    const double g = FrameCentreGsd(f, plane_up_m);
    if (std::isfinite(g) && g > 0) centre.push_back(g);
  }
  if (!centre.empty()) {
    std::nth_element(centre.begin(), centre.begin() + centre.size() / 2, centre.end());
    s.reference_gsd_m = centre[centre.size() / 2];
  }
  if (options.max_gsd_ratio > 0) s.cap_gsd_m = options.max_gsd_ratio * s.reference_gsd_m;
  // Coarse cells at the grid's right/bottom edge are partly outside it: count
  // them with their inside area so that the areas match the output's.
  for (int r = 0; r < field.min_gsd.rows; ++r) {
    const int h = std::min(field.factor, grid.height - r * field.factor);
    const float* g = field.min_gsd.ptr<float>(r);
    for (int c = 0; c < field.min_gsd.cols; ++c) {
      if (!(g[c] > 0)) continue;
      const int w = std::min(field.factor, grid.width - c * field.factor);
      const double a = static_cast<double>(w) * h * grid.res * grid.res;
      s.seen_area_m2 += a;
      if (s.cap_gsd_m > 0 && g[c] > s.cap_gsd_m) s.removed_area_m2 += a;
    }
  }
  s.removed_percent = s.seen_area_m2 > 0 ? 100.0 * s.removed_area_m2 / s.seen_area_m2 : 0;
}

void SelectViewsByGsd(const OrthoOptions& options, const Scene& scene, const Surface& surface,
                      int num_threads, OrthoGrid* grid, std::vector<FrameInfo>* frames,
                      OrthoSummary* summary) {
  const ViewGsdOptions& o = options.view_gsd;
  for (auto& f : *frames) f.gsd_weight = o.gsd_weight;
  const ViewGsdField field = MeasureViewGsd(*grid, surface, *frames, o.max_cells, num_threads);
  SummarizeViewGsd(o, *grid, *frames, surface.plane()[0], field, &summary->view_gsd);
  const ViewGsdSummary& s = summary->view_gsd;
  if (!(s.cap_gsd_m > 0)) return;
  for (auto& f : *frames) f.max_gsd_m = s.cap_gsd_m;
  LogInfo("ortho", Str() << "GSD cap " << o.max_gsd_ratio << " x " << s.reference_gsd_m
                         << " m = " << s.cap_gsd_m << " m: " << s.removed_area_m2 << " m2 ("
                         << s.removed_percent << " %) left transparent");
  if (!o.crop_to_cap || !(s.removed_area_m2 > 0)) return;
  // Crop the grid to the coarse cells a view sees within the cap.
  const cv::Mat kept = (field.min_gsd > 0) & (field.min_gsd <= s.cap_gsd_m);
  if (cv::countNonZero(kept) == 0) return;
  const cv::Rect box = cv::boundingRect(kept);
  const int F = field.factor;
  const Eigen::Vector2d a = grid->UtmOfPixel(box.x * F - 0.5, box.y * F - 0.5);
  const Eigen::Vector2d b =
      grid->UtmOfPixel((box.x + box.width) * F - 0.5, (box.y + box.height) * F - 0.5);
  const Eigen::Vector2d lo(a.x(), b.y()), hi(b.x(), a.y());
  std::vector<FrameInfo> kept_frames;
  for (auto& f : *frames) {
    f.utm_min = f.utm_min.cwiseMax(lo);
    f.utm_max = f.utm_max.cwiseMin(hi);
    if ((f.utm_min.array() < f.utm_max.array()).all()) kept_frames.push_back(std::move(f));
  }
  *frames = std::move(kept_frames);
  const int w0 = grid->width, h0 = grid->height;
  *grid = MakeOutputGrid(options, scene, surface.plane()[0], grid->res, frames);
  LogInfo("ortho", Str() << "output cropped to the cap: " << w0 << "x" << h0 << " -> "
                         << grid->width << "x" << grid->height << " px");
}

}  // namespace ortho_internal
}  // namespace evortho
