// Simulated cameras: ray-cast rendering of the world, an RGB sensor model
// (auto exposure, motion blur, shot/read noise, gain, sRGB, 8 bit) and an
// event sensor in the ESIM style.
//
// ESIM: Rebecq, Gehrig, Scaramuzza, "ESIM: an Open Event Camera Simulator",
// CoRL 2018. Per pixel a reference log level is kept; between two renders the
// log intensity is interpolated linearly in time and an event is emitted at
// every crossing of reference +- C (C per pixel, per polarity), after which
// the reference moves by C. Refractory period and background noise follow
// v2e (Hu, Liu, Delbruck, "v2e: From Video Frames to Realistic DVS Events",
// CVPRW 2021) in simplified form.
#pragma once

#include <cstdint>
#include <limits>
#include <memory>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "core/camera.h"
#include "core/rigid3.h"
#include "io/event_reader.h"
#include "sim/world.h"

namespace evortho {

// Ray-casts a camera into the world through a radiance texture cache.
class SimRenderer {
 public:
  // `radiance` caches the field to render (albedo x light); `light` lights
  // the moving cars, which are not in the cache.
  SimRenderer(const SimWorld& world, const SimTextureCache& radiance, const Camera& camera,
              SimLight light = SimLight::kDay);
  const Camera& camera() const { return camera_; }

  // Linear RGB radiance image (CV_32FC3, channels R, G, B) seen from
  // world_from_cam, with the world's cars where they are at t_s (NaN: the
  // static world without cars). Pixels whose ray misses the ground are 0.
  cv::Mat RenderRgb(const Rigid3d& world_from_cam, double t_s = kStatic) const;
  // Luminance (CV_32FC1): 0.2126 R + 0.7152 G + 0.0722 B.
  cv::Mat RenderLuminance(const Rigid3d& world_from_cam, double t_s = kStatic) const;
  static constexpr double kStatic = std::numeric_limits<double>::quiet_NaN();
  // Largest image motion (pixels) of sample points between two poses.
  double MaxPixelMotion(const Rigid3d& world_from_cam_a, const Rigid3d& world_from_cam_b) const;
  // The ground point seen through pixel (u, v) (false if missed).
  bool GroundPoint(const Rigid3d& world_from_cam, double u, double v, Eigen::Vector3d* point) const;

 private:
  template <typename F>
  void ForEachPixel(const Rigid3d& world_from_cam, double t_s, F&& f) const;
  const SimWorld& world_;
  const SimTextureCache& radiance_;
  SimLight light_;
  Camera camera_;
  std::vector<Eigen::Vector3f> rays_;  // undistorted normalised rays, row-major
};

// A texture field of radiance = albedo * light for a light condition.
std::unique_ptr<SimTextureCache> MakeRadianceCache(const SimWorld& world, SimLight light,
                                                   double base_texel_m);

struct SimRgbOptions {
  // Exposure range of the auto exposure, seconds.
  double exposure_min_s = 0.005;
  double exposure_max_s = 0.015;
  // Electrons per unit radiance (white surface in daylight = 1) per second
  // at gain 1.
  double sensitivity_e_per_s = 1.5e6;
  // Full-well capacity (electrons) = digital 1.0 at gain 1.
  double full_well_e = 6000;
  // Read noise (electrons RMS, before gain).
  double read_noise_e = 3.0;
  // Maximum analogue gain the auto exposure may add after max exposure.
  double max_gain = 8;
  // Auto-exposure target: mean linear level (fraction of full scale).
  double target_level = 0.18;
  // Maximum sub-renders integrated over the exposure (motion blur).
  int max_blur_samples = 8;

  bool Check(std::string* error) const;
};

// Exposure state of the RGB camera.
struct SimExposure {
  double exposure_s = 0.01;
  double gain = 1;
};

// Chooses exposure and gain that bring `mean_radiance` to the target.
SimExposure AutoExposure(const SimRgbOptions& options, double mean_radiance);

// Applies the sensor model to a linear radiance image integrated over the
// exposure: electrons with Poisson shot noise + read noise, gain, clipping,
// sRGB encoding, 8-bit quantisation. Returns CV_8UC3 in BGR (for PNG).
cv::Mat RgbSensorImage(const SimRgbOptions& options, const cv::Mat& radiance_rgb,
                       const SimExposure& exposure, uint64_t seed);

// sRGB transfer function of a linear value in [0, 1].
float LinearToSrgb(float v);

struct SimEventOptions {
  // Nominal contrast thresholds (log intensity), from the bias setting.
  double contrast_on = 0.275;
  double contrast_off = 0.275;
  // Per-pixel standard deviation of the thresholds (log units).
  double contrast_sigma = 0.03;
  // Refractory period, seconds.
  double refractory_s = 1e-4;
  // Background-noise event rate per pixel at daylight mid-grey, Hz; it grows
  // as 1/sqrt(intensity) in the dark (shot-noise dominated), capped at 20x.
  double noise_rate_hz = 0.1;
  // Dark-current offset added to the luminance before the log (radiance
  // units, white in daylight = 1).
  double log_eps = 2e-5;

  bool Check(std::string* error) const;
};

// Contrast threshold for a bias setting (Prophesee bias_diff_on/off style,
// 0..100): C = 0.15 + 0.0025 * bias, i.e. 0 -> 0.15, 50 -> 0.275,
// 100 -> 0.40. Higher bias = less sensitive = fewer events.
double ContrastFromBias(double bias);

// ESIM per-pixel event generator. Feed luminance images in time order.
class SimEventSensor {
 public:
  SimEventSensor(int width, int height, const SimEventOptions& options, uint64_t seed);

  // Starts (or restarts after a gap) at time t: the reference levels are set
  // to the current image, no events.
  void Reset(const cv::Mat& luminance, double t_s);
  // Advances to time t_s > previous time; appends the events of (t_prev, t]
  // sorted by time.
  void Step(const cv::Mat& luminance, double t_s, std::vector<Event>* events);

  bool started() const { return started_; }
  double time_s() const { return t_prev_; }
  // The current log level of each pixel (reference; CV_32F) for tests.
  const std::vector<float>& reference() const { return reference_; }
  float LogOf(float luminance) const;
  const std::vector<float>& contrast_on() const { return c_on_; }
  const std::vector<float>& contrast_off() const { return c_off_; }

 private:
  int width_, height_;
  SimEventOptions options_;
  uint64_t seed_;
  uint64_t step_ = 0;
  bool started_ = false;
  double t_prev_ = 0;
  std::vector<float> reference_, last_log_, c_on_, c_off_;
  std::vector<double> last_event_t_;
};

}  // namespace evortho
