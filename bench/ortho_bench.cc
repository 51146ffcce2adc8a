// Ortho benchmark: a synthetic survey (textured ground rendered into a grid of
// nadir frames, written as PNG files so the build streams them from disk like
// a real one), mosaicked at a given resolution. Prints output megapixels,
// wall and CPU time, MP/s and peak RSS. With --warped DIR it also writes
// every frame warped onto the mosaic grid (with alpha, as TIFF) so that the
// same input can be blended by enblend for comparison (bench/ortho_vs_enblend.sh).
//
//   ortho_bench --rows 6 --cols 8 --resolution 0.01 --out /tmp/b.tif
#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/attitude.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/orthomosaic.h"

using namespace evortho;

namespace {

double TextureAt(double e, double n, int ch) {
  const double a = std::sin(2 * M_PI * e / (3.1 + ch)) * std::cos(2 * M_PI * n / 2.3);
  const double b = std::sin(2 * M_PI * (e + 0.7 * n) / 7.7 + ch);
  const double c = std::sin(2 * M_PI * e / 0.9) * std::sin(2 * M_PI * n / 1.1);
  return 128 + 45 * a + 35 * b + 20 * c;
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + 1e-6 * (u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("evortho ortho benchmark");
  int rows = 4, cols = 6, width = 640, height = 480, threads = 2;
  double resolution = 0.02, altitude = 30, spacing_x = 25, spacing_y = 20, gain_spread = 0.25;
  std::string out = "/tmp/ortho_bench.tif", work = "/tmp/ortho_bench_frames", blend = "multiband";
  app.add_option("--rows", rows);
  app.add_option("--cols", cols);
  app.add_option("--width", width);
  app.add_option("--height", height);
  app.add_option("--resolution", resolution, "m/px");
  app.add_option("--altitude", altitude);
  app.add_option("--spacing-x", spacing_x);
  app.add_option("--spacing-y", spacing_y);
  app.add_option("--gain-spread", gain_spread, "per-frame exposure gains in 1 +- spread");
  app.add_option("--threads", threads);
  app.add_option("--blend", blend);
  app.add_option("--work", work, "folder for the rendered frames");
  app.add_option("--out", out);
  CLI11_PARSE(app, argc, argv);

  Scene scene;
  scene.site = SiteFrame(Geodetic{30.27, -97.74, 200.0});
  Camera cam = PinholeFromFov(width, height, 70);
  cam.camera_id = 1;
  scene.cameras[1] = cam;
  scene.ground_up_m = 0;
  std::filesystem::create_directories(work);
  Timer t_render;
  int id = 1;
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c, ++id) {
      Image im;
      im.image_id = id;
      im.camera_id = 1;
      im.name = "f" + std::to_string(id) + ".png";
      im.path = work + "/" + im.name;
      const Eigen::Vector3d center(c * spacing_x, r * spacing_y, altitude);
      const Eigen::Matrix3d cfw = WorldFromCamRotation(Attitude{0, -90, 0}).transpose();
      im.cam_from_world = Rigid3d(Eigen::Quaterniond(cfw), -(cfw * center));
      im.pose_source = PoseSource::kGiven;
      if (!std::filesystem::exists(im.path)) {
        const double gain = 1 + gain_spread * std::sin(1.7 * id);
        cv::Mat img(height, width, CV_8UC3);
        const Rigid3d wfc = im.cam_from_world.Inverse();
        for (int v = 0; v < height; ++v)
          for (int u = 0; u < width; ++u) {
            const Eigen::Vector3d ray = wfc.rotation * cam.CamFromImg(Eigen::Vector2d(u, v));
            const Eigen::Vector3d p = center + (-altitude / ray.z()) * ray;
            // Small site: UTM ~ ENU + offset is good enough for a benchmark.
            for (int ch = 0; ch < 3; ++ch)
              img.at<cv::Vec3b>(v, u)[ch] = cv::saturate_cast<uchar>(gain * TextureAt(p.x(), p.y(), ch));
          }
        cv::imwrite(im.path, img);
      }
      scene.images.push_back(im);
    }
  std::fprintf(stderr, "frames ready in %.1f s\n", t_render.ElapsedSeconds());

  OrthoOptions o;
  o.resolution_m = resolution;
  o.num_threads = threads;
  o.blend.mode = BlendModeFromName(blend);
  const double cpu0 = CpuSeconds();
  Timer t;
  const OrthoSummary s = BuildOrthomosaic(o, scene, out);
  const double wall = t.ElapsedSeconds(), cpu = CpuSeconds() - cpu0;
  const double mp = static_cast<double>(s.width) * s.height / 1e6;
  std::printf("output %d x %d = %.1f MP (%.1f MP covered) at %.3f m/px, %d frames, blend %s\n",
              s.width, s.height, mp, s.covered_pixels / 1e6, resolution, s.num_frames_used,
              blend.c_str());
  std::printf("wall %.1f s, cpu %.1f s, %.2f MP/s wall, %.2f MP/s per cpu-second, peak RSS %.0f MB\n",
              wall, cpu, mp / wall, mp / cpu, PeakRssBytes() / 1048576.0);
  return 0;
}
