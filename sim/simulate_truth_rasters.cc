// Simulate step: the true orthophoto and surface heights
// (sim/simulate_internal.h).
#include <algorithm>
#include <cmath>
#include <memory>

#include "core/logging.h"
#include "io/geotiff.h"
#include "sim/simulate_internal.h"

namespace evortho::sim_internal {

void WriteTruthRasters(const SimulatorOptions& o, const SimScene& scene,
                       const std::string& out_dir) {
  constexpr double kDeg = 3.14159265358979323846 / 180.0;
  const SimFlight& flight = scene.flight();
  const SimWorld& world = scene.world();
  const Eigen::Vector3d origin = scene.origin();
  const Eigen::Vector4d b = flight.TrackBounds();
  const double half_w = o.flight.altitude_m * std::tan(0.5 * o.rgb_hfov_deg * kDeg) * 1.2 + 5;
  // Pixels of gsd grid metres (x0, y1 relative to the origin, grid metres);
  // the world is sampled at the ground point of each pixel centre.
  const double gsd = o.truth_gsd_m;
  const double k = scene.grid_scale();
  const double x0 = std::floor(k * (b[0] - half_w) / gsd) * gsd;
  const double y1 = std::ceil(k * (b[3] + half_w) / gsd) * gsd;
  const int width = static_cast<int>(std::ceil((k * (b[2] + half_w) - x0) / gsd));
  const int height = static_cast<int>(std::ceil((y1 - k * (b[1] - half_w)) / gsd));
  const GeoTransform gt{x0 + origin.x(), gsd, 0, y1 + origin.y(), 0, -gsd};
  GeoTiffWriterOptions wopt;
  wopt.alpha = false;
  wopt.overview_factors = {2, 4, 8};
  GeoTiffWriter tif(out_dir + "/truth/world.tif", width, height, 3, CV_8U, gt, scene.crs(), wopt);
  const bool dsm = o.buildings > 0;
  std::unique_ptr<GeoTiffWriter> dsm_tif;
  if (dsm) {
    GeoTiffWriterOptions dopt;
    dopt.alpha = false;
    dsm_tif = std::make_unique<GeoTiffWriter>(out_dir + "/truth/dsm.tif", width, height, 1, CV_32F,
                                              gt, scene.crs(), dopt);
  }
  const int tile = 512;
  const int tiles_x = (width + tile - 1) / tile, tiles_y = (height + tile - 1) / tile;
  ProgressCounter progress("simulate world.tif", static_cast<int64_t>(tiles_x) * tiles_y);
  for (int ty = 0; ty < tiles_y; ++ty) {
    for (int tx = 0; tx < tiles_x; ++tx) {
      const int w = std::min(tile, width - tx * tile), h = std::min(tile, height - ty * tile);
      cv::Mat block(h, w, CV_8UC3);
      cv::Mat dsm_block(h, w, CV_32FC1);
#pragma omp parallel for schedule(dynamic, 8)
      for (int r = 0; r < h; ++r) {
        for (int c = 0; c < w; ++c) {
          const double x = (x0 + (tx * tile + c + 0.5) * gsd) / k;
          const double y = (y1 - (ty * tile + r + 0.5) * gsd) / k;
          const Albedo a = world.AlbedoAt(x, y, gsd / k);
          block.at<cv::Vec3b>(r, c) =
              cv::Vec3b(static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[2]))),
                        static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[1]))),
                        static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[0]))));
          if (dsm)
            dsm_block.at<float>(r, c) = static_cast<float>(world.HeightAt(x, y) + origin.z());
        }
      }
      tif.Write(tx * tile, ty * tile, block);
      if (dsm_tif) dsm_tif->Write(tx * tile, ty * tile, dsm_block);
      progress.Step();
    }
  }
  tif.Close();
  if (dsm_tif) dsm_tif->Close();
  progress.Finish();
  LogInfo("simulate",
          Str() << "truth/world.tif " << width << "x" << height << " px at " << gsd << " m/px");
}

}  // namespace evortho::sim_internal
