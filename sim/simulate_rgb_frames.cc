// Simulate step: the RGB frames, the true intensity at the event camera and
// the true poses (sim/simulate_internal.h).
#include <algorithm>
#include <cmath>
#include <cstdio>

#include <opencv2/core.hpp>

#include "core/logging.h"
#include "io/image_io.h"
#include "sim/simulate_internal.h"

namespace evortho::sim_internal {

std::vector<double> RgbFrameTimes(const SimulatorOptions& o, double duration) {
  std::vector<double> frame_t;
  for (int k = 0;; ++k) {
    const double t = 0.5 / o.rgb_rate_hz + k / o.rgb_rate_hz;
    if (t > duration - 0.5 * o.rgb.exposure_max_s) break;
    frame_t.push_back(t);
  }
  return frame_t;
}

nlohmann::json WriteRgbFrames(const SimulatorOptions& o, const SimScene& scene,
                              const std::vector<double>& frame_t, const std::string& out_dir) {
  const SimFlight& flight = scene.flight();
  const SimWorld& world = scene.world();
  const Camera cam0 = SimEventCamera(o);
  const Camera cam1 = SimRgbCamera(o);
  const Rigid3d cam0_from_cam1 = SimCam1FromCam0(o).Inverse();
  // Cars move during the exposure (blurred like the ground) and are in the
  // true intensity frames too (in daylight reflectance).
  SimRenderer rgb_renderer(world, scene.radiance(), cam1, SimLightFromName(o.light));
  SimRenderer truth_renderer(world, scene.truth(), cam0);

  // Poses are written in the output CRS (the grid axes are the world axes).
  auto pose_row = [&](std::ostream& out, const char* sensor, double t, const Rigid3d& w) {
    const Eigen::Vector3d p = scene.GridFromWorld(w.translation);
    const Eigen::Quaterniond q = w.rotation.normalized();
    char buf[256];
    std::snprintf(buf, sizeof(buf), "%s,%.6f,%.4f,%.4f,%.4f,%.9f,%.9f,%.9f,%.9f\n", sensor, t,
                  p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z());
    out << buf;
  };
  AtomicText frames_csv(out_dir + "/rgb/frames.csv");
  AtomicText truth_frames_csv(out_dir + "/truth/cam0/frames.csv");
  AtomicText poses_csv(out_dir + "/truth/poses.csv");
  frames_csv.out() << "file,t\n";
  truth_frames_csv.out() << "file,t\n";
  poses_csv.out() << "sensor,t,easting,northing,up,qw,qx,qy,qz\n";
  nlohmann::json exposures = nlohmann::json::array();
  {
    // Prime the auto exposure on the first frame's scene.
    SimExposure exposure;
    {
      const double t0 = frame_t.empty() ? 0 : frame_t[0];
      const cv::Mat first = rgb_renderer.RenderLuminance(flight.WorldFromCam0(t0) * cam0_from_cam1, t0);
      exposure = AutoExposure(o.rgb, cv::mean(first)[0]);
    }
    ProgressCounter progress("simulate rgb", static_cast<int64_t>(frame_t.size()));
    for (size_t k = 0; k < frame_t.size(); ++k) {
      ThrowIfCancelled();
      const double t = frame_t[k];
      const double ta = t - 0.5 * exposure.exposure_s, tb = t + 0.5 * exposure.exposure_s;
      const Rigid3d wa = flight.WorldFromCam0(ta) * cam0_from_cam1;
      const Rigid3d wb = flight.WorldFromCam0(tb) * cam0_from_cam1;
      const double blur_px = rgb_renderer.MaxPixelMotion(wa, wb);
      const int n = std::clamp(static_cast<int>(std::ceil(2 * blur_px)), 1, o.rgb.max_blur_samples);
      cv::Mat acc = cv::Mat::zeros(cam1.height, cam1.width, CV_32FC3);
      for (int s = 0; s < n; ++s) {
        const double ts = n == 1 ? t : ta + (tb - ta) * s / (n - 1);
        acc += rgb_renderer.RenderRgb(flight.WorldFromCam0(ts) * cam0_from_cam1, ts);
      }
      acc *= 1.0 / n;
      const cv::Mat img = RgbSensorImage(o.rgb, acc, exposure, o.seed * 1000003ULL + k);
      const std::string name = FrameName(static_cast<int>(k));
      WriteImageAtomic(out_dir + "/rgb/" + name, img);
      char tbuf[64];
      std::snprintf(tbuf, sizeof(tbuf), "%.6f", t);
      frames_csv.out() << name << "," << tbuf << "\n";
      exposures.push_back({{"file", name},
                           {"t", t},
                           {"exposure_s", exposure.exposure_s},
                           {"gain", exposure.gain},
                           {"blur_samples", n},
                           {"blur_px", blur_px}});
      const Rigid3d w0 = flight.WorldFromCam0(t);
      pose_row(poses_csv.out(), "events", t, w0);
      pose_row(poses_csv.out(), "rgb", t, w0 * cam0_from_cam1);
      if (o.truth_frames) {
        const cv::Mat truth = truth_renderer.RenderLuminance(w0, t);
        WriteImageAtomic(out_dir + "/truth/cam0/" + name, LinearToSrgb8(truth));
        truth_frames_csv.out() << name << "," << tbuf << "\n";
      }
      // Auto exposure for the next frame from this frame's mean scene level.
      cv::Mat lum;
      cv::Mat ch[3];
      cv::split(acc, ch);
      lum = 0.2126 * ch[0] + 0.7152 * ch[1] + 0.0722 * ch[2];
      // Metering ignores the brightest 2 % (glare) like centre-weighted AE.
      exposure = AutoExposure(o.rgb, cv::mean(lum)[0]);
      progress.Step();
    }
    progress.Finish();
  }
  frames_csv.Commit();
  truth_frames_csv.Commit();
  poses_csv.Commit();
  return exposures;
}

}  // namespace evortho::sim_internal
