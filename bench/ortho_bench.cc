// Ortho benchmark: a synthetic survey (textured ground rendered into a grid of
// nadir frames, written as PNG files so the build streams them from disk like
// a real one), mosaicked at a given resolution. Prints output megapixels,
// wall and CPU time, MP/s and peak RSS. With --warped DIR it also writes
// every frame warped onto the mosaic grid (with alpha, as TIFF) so that the
// same input can be blended by enblend for comparison (bench/enblend_vs_evortho.sh).
//
//   ortho_bench --rows 6 --cols 8 --resolution 0.01 --out /tmp/b.tif
//   ortho_bench --rows 2 --cols 3 --export-warped /tmp/layers   (after the timed build)
//
// The exported layers are what evortho's blender starts from: each frame
// backward-mapped (bilinear) onto the mosaic grid with its exposure gain,
// alpha = where the frame sees the ground, cropped to its footprint and
// placed on the canvas by the TIFF XPOSITION/YPOSITION tags (XRESOLUTION 1),
// uncompressed RGBA 8 bit -- the layout enblend/nona use for cropped layers.
#include <sys/resource.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include <tiffio.h>
#include <CLI/CLI.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/attitude.h"
#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"
#include "ortho/ortho_internal.h"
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

// Writes every frame of `scene` warped onto the grid of the mosaic `s` as a
// cropped RGBA TIFF layer (see the top comment). Returns the layer count.
int ExportWarped(const Scene& scene, const OrthoSummary& s, const std::string& dir) {
  using namespace ortho_internal;
  std::filesystem::create_directories(dir);
  OrthoGrid grid;
  grid.site = scene.site;
  grid.res = s.resolution_m;
  grid.x0 = s.geotransform[0];
  grid.y0 = s.geotransform[3];
  grid.width = s.width;
  grid.height = s.height;
  const double plane_up = scene.ground_up_m.value_or(0.0);  // no points: the plane
  grid.h_ref = scene.site.origin().alt_m + plane_up;
  int written = 0;
  for (int k = 0; k < static_cast<int>(scene.images.size()); ++k) {
    const Image& im = scene.images[k];
    FrameInfo f;
    f.image_index = k;
    f.camera = &scene.cameras.at(im.camera_id);
    f.R = im.cam_from_world.rotation.toRotationMatrix();
    f.t = im.cam_from_world.translation;
    f.center = CenterInWorld(im.cam_from_world);
    Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
    for (const auto& p : FootprintOnPlane(*f.camera, im.cam_from_world, plane_up, 4.0)) {
      const Eigen::Vector3d u = scene.site.UtmFromEnu(p);
      const Eigen::Vector2d px = grid.PixelOfUtm(u.x(), u.y());
      lo = lo.cwiseMin(px);
      hi = hi.cwiseMax(px);
    }
    const cv::Rect box = cv::Rect(cv::Point(static_cast<int>(std::floor(lo.x())) - 1,
                                            static_cast<int>(std::floor(lo.y())) - 1),
                                  cv::Point(static_cast<int>(std::ceil(hi.x())) + 2,
                                            static_cast<int>(std::ceil(hi.y())) + 2)) &
                         cv::Rect(0, 0, grid.width, grid.height);
    if (box.area() <= 0) continue;
    const cv::Mat img = cv::imread(im.path, cv::IMREAD_COLOR);
    if (img.empty()) throw Error("cannot read", im.path);
    const cv::Scalar gain =
        k < static_cast<int>(s.exposure.gains.size()) ? s.exposure.gains[k] : cv::Scalar::all(1);
    const std::string path = dir + "/layer" + std::to_string(1000 + k).substr(1) + ".tif";
    TIFF* tif = TIFFOpen(path.c_str(), "w8");
    if (!tif) throw Error("cannot create", path);
    TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, box.width);
    TIFFSetField(tif, TIFFTAG_IMAGELENGTH, box.height);
    TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 4);
    TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
    TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
    TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
    const uint16_t extra[1] = {EXTRASAMPLE_UNASSALPHA};
    TIFFSetField(tif, TIFFTAG_EXTRASAMPLES, 1, extra);
    TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_NONE);
    TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 64);
    TIFFSetField(tif, TIFFTAG_RESOLUTIONUNIT, RESUNIT_INCH);
    TIFFSetField(tif, TIFFTAG_XRESOLUTION, 1.0f);
    TIFFSetField(tif, TIFFTAG_YRESOLUTION, 1.0f);
    TIFFSetField(tif, TIFFTAG_XPOSITION, static_cast<float>(box.x));
    TIFFSetField(tif, TIFFTAG_YPOSITION, static_cast<float>(box.y));
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLWIDTH, grid.width);
    TIFFSetField(tif, TIFFTAG_PIXAR_IMAGEFULLLENGTH, grid.height);
    constexpr int kStrip = 256;  // rows warped at a time (bounded memory)
    for (int r0 = 0; r0 < box.height; r0 += kStrip) {
      const cv::Rect strip(box.x, box.y + r0, box.width, std::min(kStrip, box.height - r0));
      cv::Mat x, y, z_ref, mx, my, score;
      grid.EnuField(strip, &x, &y, &z_ref);
      const cv::Mat z(strip.size(), CV_64F, cv::Scalar(plane_up));
      ProjectRegion(f, x, y, z, 0, &mx, &my, &score);
      cv::Mat warped;
      cv::remap(img, warped, mx, my, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
      cv::Mat wf;
      warped.convertTo(wf, CV_32F);
      cv::multiply(wf, gain, wf);
      wf.convertTo(warped, CV_8U);
      cv::Mat rgba;
      cv::cvtColor(warped, rgba, cv::COLOR_BGR2RGBA);
      std::vector<cv::Mat> planes;
      cv::split(rgba, planes);
      planes[3] = mx >= 0.f;
      for (int c = 0; c < 3; ++c) planes[c].setTo(0, ~planes[3]);
      cv::merge(planes, rgba);
      for (int r = 0; r < strip.height; ++r)
        if (TIFFWriteScanline(tif, rgba.ptr(r), r0 + r, 0) < 0) {
          TIFFClose(tif);
          throw Error("write failed", path);
        }
    }
    TIFFClose(tif);
    ++written;
  }
  return written;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("evortho ortho benchmark");
  int rows = 4, cols = 6, width = 640, height = 480, threads = 2;
  double resolution = 0.02, altitude = 30, spacing_x = 25, spacing_y = 20, gain_spread = 0.25;
  std::string out = "/tmp/ortho_bench.tif", work = "/tmp/ortho_bench_frames", blend = "multiband";
  std::string seams = "graphcut", export_warped;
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
  app.add_option("--seams", seams, "graphcut or score");
  app.add_option("--export-warped", export_warped,
                 "after the build, write every frame warped onto the mosaic grid "
                 "(cropped RGBA TIFF layers for enblend) into this folder");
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
              img.at<cv::Vec3b>(v, u)[ch] =
                  cv::saturate_cast<uchar>(gain * TextureAt(p.x(), p.y(), ch));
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
  o.seams.mode = SeamModeFromName(seams);
  const double cpu0 = CpuSeconds();
  Timer t;
  const OrthoSummary s = BuildOrthomosaic(o, scene, out);
  const double wall = t.ElapsedSeconds(), cpu = CpuSeconds() - cpu0;
  const double mp = static_cast<double>(s.width) * s.height / 1e6;
  std::printf("output %d x %d = %.1f MP (%.1f MP covered) at %.3f m/px, %d frames, blend %s\n",
              s.width, s.height, mp, s.covered_pixels / 1e6, resolution, s.num_frames_used,
              blend.c_str());
  std::printf(
      "wall %.1f s, cpu %.1f s, %.2f MP/s wall, %.2f MP/s per cpu-second, peak RSS %.0f MB\n", wall,
      cpu, mp / wall, mp / cpu, PeakRssBytes() / 1048576.0);
  std::printf("seams %s: %.2f s (%d x %d coarse cells of %d px, %lld cells moved)\n",
              s.seams.mode.c_str(), s.seams.seconds, s.seams.width, s.seams.height, s.seams.cell_px,
              static_cast<long long>(s.seams.num_cells_changed));
  std::fflush(stdout);
  if (!export_warped.empty()) {
    Timer te;
    const int n = ExportWarped(scene, s, export_warped);
    std::printf("exported %d warped layers (canvas %d x %d) to %s in %.1f s\n", n, s.width,
                s.height, export_warped.c_str(), te.ElapsedSeconds());
  }
  return 0;
}
