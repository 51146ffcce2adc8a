// BuildOrthomosaic steps 2 and 3: the output resolution and the output grid
// (ortho/ortho_internal.h).
#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/logging.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {
namespace {

// The whole tiles of the imposed grid that the UTM box lo..hi touches,
// clipped to that grid (at least one tile).
void ImposeGrid(const OrthoOptions& options, const Scene& scene, const Eigen::Vector2d& lo,
                const Eigen::Vector2d& hi, OrthoGrid* grid) {
  const ImposedGrid& g = options.imposed_grid;
  if (scene.site.utm().Epsg() != g.epsg)
    throw Error(Str() << "the imposed grid is in EPSG:" << g.epsg << " but the site is in EPSG:"
                      << scene.site.utm().Epsg() << " (" << scene.site.utm().Name() << ")",
                "", "imposed grid epsg");
  const int ts = options.tile_size;
  const double tile_m = ts * g.resolution_m;
  const int tiles_x = (g.width_px + ts - 1) / ts, tiles_y = (g.height_px + ts - 1) / ts;
  auto clamp_tile = [](double v, int n) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(n)));
  };
  const int tx0 =
      std::min(clamp_tile(std::floor((lo.x() - g.x0_m) / tile_m), tiles_x), tiles_x - 1);
  const int ty0 =
      std::min(clamp_tile(std::floor((g.y0_m - hi.y()) / tile_m), tiles_y), tiles_y - 1);
  const int tx1 = std::max(clamp_tile(std::ceil((hi.x() - g.x0_m) / tile_m), tiles_x), tx0 + 1);
  const int ty1 = std::max(clamp_tile(std::ceil((g.y0_m - lo.y()) / tile_m), tiles_y), ty0 + 1);
  grid->x0 = g.x0_m + tx0 * tile_m;
  grid->y0 = g.y0_m - ty0 * tile_m;
  grid->width = std::min(tx1 * ts, g.width_px) - tx0 * ts;
  grid->height = std::min(ty1 * ts, g.height_px) - ty0 * ts;
  LogInfo("ortho", Str() << "imposed grid: tiles " << tx0 << ".." << tx1 - 1 << " x " << ty0 << ".."
                         << ty1 - 1 << " of " << tiles_x << " x " << tiles_y);
}

}  // namespace

double ChooseResolution(const OrthoOptions& options, std::vector<double> gsds, OrthoSummary* out) {
  OrthoSummary& summary = *out;
  if (!gsds.empty()) {
    std::nth_element(gsds.begin(), gsds.begin() + gsds.size() / 2, gsds.end());
    summary.median_gsd_m = gsds[gsds.size() / 2];
  }
  double res = options.resolution_m;
  if (options.imposed_grid.valid()) {
    res = options.imposed_grid.resolution_m;
  } else if (res <= 0) {
    if (!(summary.median_gsd_m > 0)) throw Error("resolution auto: no GSD could be computed");
    res = summary.median_gsd_m;
    LogInfo("ortho", Str() << "resolution auto = median GSD " << res << " m/px");
  } else if (summary.median_gsd_m > 0 &&
             summary.median_gsd_m / res > options.oversampling_warn_factor) {
    LogWarning("ortho", Str() << "resolution " << res << " m/px oversamples the input (median GSD "
                              << summary.median_gsd_m << " m/px, " << summary.median_gsd_m / res
                              << "x)");
  }
  return res;
}

OrthoGrid MakeOutputGrid(const OrthoOptions& options, const Scene& scene, double plane_up,
                         double res, std::vector<FrameInfo>* frames_io) {
  std::vector<FrameInfo>& frames = *frames_io;
  Eigen::Vector2d lo = frames[0].utm_min, hi = frames[0].utm_max;
  for (const auto& f : frames) {
    lo = lo.cwiseMin(f.utm_min);
    hi = hi.cwiseMax(f.utm_max);
  }
  lo.array() -= options.extent_margin_m;
  hi.array() += options.extent_margin_m;
  OrthoGrid grid;
  grid.site = scene.site;
  grid.res = res;
  if (options.imposed_grid.valid()) {
    ImposeGrid(options, scene, lo, hi, &grid);
  } else {
    grid.x0 = std::floor(lo.x() / res) * res;
    grid.y0 = std::ceil(hi.y() / res) * res;
    const double w_d = std::ceil((hi.x() - grid.x0) / res);
    const double h_d = std::ceil((grid.y0 - lo.y()) / res);
    if (w_d * h_d > 4e10 || w_d > 2e6 || h_d > 2e6)
      throw Error(Str() << "output would be " << w_d << "x" << h_d
                        << " px: check the poses or the resolution");
    grid.width = std::max(1, static_cast<int>(w_d));
    grid.height = std::max(1, static_cast<int>(h_d));
  }
  grid.h_ref = scene.site.origin().alt_m + plane_up;
  for (auto& f : frames) {
    const Eigen::Vector2d a = grid.PixelOfUtm(f.utm_min.x(), f.utm_max.y());
    const Eigen::Vector2d b = grid.PixelOfUtm(f.utm_max.x(), f.utm_min.y());
    f.px_min = a.array().floor().cast<int>() - 1;
    f.px_max = b.array().ceil().cast<int>() + 1;
  }
  return grid;
}

}  // namespace evortho::ortho_internal
