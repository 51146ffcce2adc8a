// BuildOrthomosaic step 6: tiles rendered in parallel and streamed to the
// GeoTIFF writer, with the decimated preview and source labels
// (ortho/ortho_internal.h).
#include <omp.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <mutex>

#include "core/logging.h"
#include "io/geotiff.h"
#include "ortho/ortho_internal.h"

namespace evortho::ortho_internal {

void StreamTiles(const OrthoOptions& options, const Scene& scene, const OrthoGrid& grid,
                 const Surface& surface, const std::vector<FrameInfo>& frames, int out_ch,
                 const CoarseSeamLabels* seams, int threads, const std::string& output_path,
                 OrthoSummary* out) {
  OrthoSummary& summary = *out;
  GeoTiffWriterOptions gopt = options.geotiff;
  gopt.tile_size = options.tile_size;
  gopt.alpha = true;
  const int depth = summary.bits_per_sample == 16 ? CV_16U : CV_8U;
  GeoTiffWriter writer(output_path, grid.width, grid.height, out_ch + 1, depth,
                       summary.geotransform, CrsFromEpsg(summary.epsg), gopt);
  std::unique_ptr<GeoTiffWriter> label_writer;
  if (!options.labels_path.empty()) {
    GeoTiffWriterOptions lopt = gopt;
    lopt.alpha = false;
    lopt.cog = false;
    lopt.overview_factors.clear();
    lopt.nodata = 0;
    label_writer =
        std::make_unique<GeoTiffWriter>(options.labels_path, grid.width, grid.height, 1, CV_16U,
                                        summary.geotransform, CrsFromEpsg(summary.epsg), lopt);
  }
  // Small decimated copies for the preview and the seamlines.
  const int preview_step = std::max(
      1, (std::max(grid.width, grid.height) + options.preview_max_px - 1) / options.preview_max_px);
  cv::Mat preview((grid.height + preview_step - 1) / preview_step,
                  (grid.width + preview_step - 1) / preview_step, CV_MAKETYPE(depth, out_ch + 1),
                  cv::Scalar::all(0));
  const int seam_step = std::max(1, (std::max(grid.width, grid.height) + 2047) / 2048);
  cv::Mat seam_labels((grid.height + seam_step - 1) / seam_step,
                      (grid.width + seam_step - 1) / seam_step, CV_16U, cv::Scalar(0));
  ImageCache cache(scene, frames, out_ch, static_cast<int64_t>(options.cache_mb) << 20, depth);
  const int ts = options.tile_size;
  const int tiles_x = (grid.width + ts - 1) / ts;
  const int tiles_y = (grid.height + ts - 1) / ts;
  const int num_tiles = tiles_x * tiles_y;
  summary.num_tiles = num_tiles;
  TileRenderer renderer(grid, surface, frames, cache, options, out_ch);
  if (seams) renderer.SetSeamLabels(seams);
  renderer.SetCoarseGsd(kCoarseSourceRatio * summary.view_gsd.reference_gsd_m);
  ProgressCounter progress("ortho", num_tiles);
  int64_t covered = 0, coarse = 0;
  int empty = 0;
  std::exception_ptr failure;
  std::mutex failure_mutex;
#pragma omp parallel for schedule(dynamic, 1) num_threads(threads) reduction(+ : covered, coarse, empty)
  for (int t = 0; t < num_tiles; ++t) {
    const ScopedSink in_worker(progress.sink());  // the call's sink (core/call_context.h)
    {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (failure) continue;
    }
    try {
      ThrowIfCancelled();
      const int tx = t % tiles_x, ty = t / tiles_x;
      const cv::Rect tile(tx * ts, ty * ts, std::min(ts, grid.width - tx * ts),
                          std::min(ts, grid.height - ty * ts));
      int64_t n_cov = 0, n_coarse = 0;
      cv::Mat labels;
      cv::Mat out = renderer.Render(tile, &n_cov, &labels, &n_coarse);
      covered += n_cov;
      coarse += n_coarse;
      // Decimated copies (disjoint pixels per tile: no lock needed).
      auto decimate = [&](const cv::Mat& src, cv::Mat* dst, int step) {
        const int es = static_cast<int>(src.elemSize());
        for (int r = (step - tile.y % step) % step; r < tile.height; r += step)
          for (int c = (step - tile.x % step) % step; c < tile.width; c += step)
            std::memcpy(dst->ptr((tile.y + r) / step) + ((tile.x + c) / step) * es,
                        src.ptr(r) + c * es, es);
      };
      decimate(out, &preview, preview_step);
      decimate(labels, &seam_labels, seam_step);
      if (n_cov == 0) {
        ++empty;
      } else {
#pragma omp critical(ortho_geotiff_write)
        {
          writer.Write(tile.x, tile.y, out);
          if (label_writer) label_writer->Write(tile.x, tile.y, labels);
        }
      }
      progress.Step();
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  progress.Finish();
  writer.Close();
  if (label_writer) label_writer->Close();
  if (!options.preview_path.empty()) WritePreview(options.preview_path, preview);
  if (!options.footprints_geojson_path.empty())
    WriteFootprintsGeoJson(options.footprints_geojson_path, scene, frames, summary.epsg);
  if (!options.seamlines_geojson_path.empty())
    WriteSeamlinesGeoJson(options.seamlines_geojson_path, grid, seam_labels, seam_step,
                          summary.epsg);
  summary.covered_pixels = covered;
  ViewGsdSummary& vg = summary.view_gsd;
  vg.coarse_source_pixels = coarse;
  vg.coarse_source_area_m2 = static_cast<double>(coarse) * grid.res * grid.res;
  vg.coarse_source_percent = covered > 0 ? 100.0 * coarse / covered : 0;
  summary.num_empty_tiles = empty;
  summary.frame_reads = cache.reads();
}

}  // namespace evortho::ortho_internal
