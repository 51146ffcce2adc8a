#include "sim/camera.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace evortho {
namespace {

inline uint64_t SplitMix(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// Small fast generator (xoshiro-like quality is not needed here).
struct FastRng {
  uint64_t s;
  explicit FastRng(uint64_t seed) : s(SplitMix(seed) | 1) {}
  uint64_t Next() {
    s ^= s << 13;
    s ^= s >> 7;
    s ^= s << 17;
    return s;
  }
  double Uniform() { return (Next() >> 11) * (1.0 / 9007199254740992.0); }
  double Normal() {
    // Box-Muller.
    const double u1 = std::max(Uniform(), 1e-300), u2 = Uniform();
    return std::sqrt(-2 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  double Poisson(double lambda) {
    if (lambda > 30) return std::max(0.0, lambda + std::sqrt(lambda) * Normal());
    // Knuth.
    const double l = std::exp(-lambda);
    double p = 1;
    int k = 0;
    do {
      ++k;
      p *= Uniform();
    } while (p > l);
    return k - 1;
  }
};

// Images with more pixels than this are processed with OpenMP threads.
constexpr int64_t kParallelPixels = 120000;

}  // namespace

// ---- rendering --------------------------------------------------------------

SimRenderer::SimRenderer(const SimWorld& world, const SimTextureCache& radiance,
                         const Camera& camera, SimLight light)
    : world_(world), radiance_(radiance), light_(light), camera_(camera) {
  rays_.resize(static_cast<size_t>(camera.width) * camera.height);
#pragma omp parallel for schedule(static)
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector3d r = camera.CamFromImg(Eigen::Vector2d(u, v));
      rays_[static_cast<size_t>(v) * camera.width + u] = r.cast<float>();
    }
  }
}

template <typename F>
void SimRenderer::ForEachPixel(const Rigid3d& world_from_cam, double t_s, F&& f) const {
  const std::vector<SimCarPose> cars =
      std::isfinite(t_s) ? world_.CarsAt(t_s) : std::vector<SimCarPose>();
  const Eigen::Matrix3d r = world_from_cam.rotation.toRotationMatrix();
  const Eigen::Vector3d o = world_from_cam.translation;
  const double inv_f = 1.0 / camera_.fx;
  // Small images: threads cost more than they save (barrier spinning on a
  // loaded machine), so only large renders run in parallel.
  const bool parallel = static_cast<int64_t>(camera_.width) * camera_.height > kParallelPixels;
#pragma omp parallel for schedule(dynamic, 8) if (parallel)
  for (int v = 0; v < camera_.height; ++v) {
    for (int u = 0; u < camera_.width; ++u) {
      const Eigen::Vector3f& ray = rays_[static_cast<size_t>(v) * camera_.width + u];
      const Eigen::Vector3d d_cam = ray.cast<double>();
      const double norm = d_cam.norm();
      const Eigen::Vector3d d = r * (d_cam / norm);
      Eigen::Vector3d hit;
      int surface;
      if (!world_.Intersect(o, d, &hit, &surface)) {
        f(u, v, Eigen::Vector3f::Zero());
        continue;
      }
      // Footprint: distance / focal length, stretched by the obliquity.
      const double dist = (hit - o).norm();
      const double obliq = surface <= -2 ? 1.0 : std::max(0.2, std::abs(d.z()));
      const double fp = dist * inv_f / (norm * obliq) * norm;
      Eigen::Vector3f rad;
      Albedo car;
      if (surface == -1 && !cars.empty() && SimWorld::CarAlbedoAt(cars, hit.x(), hit.y(), &car))
        rad = car.cwiseProduct(RadianceAt(world_, light_, hit.x(), hit.y(), fp, -1));
      else
        rad = radiance_.Sample(hit.x(), hit.y(), fp);
      if (surface <= -2) rad *= 0.45f;  // walls: sky-lit only
      f(u, v, rad);
    }
  }
}

cv::Mat SimRenderer::RenderRgb(const Rigid3d& world_from_cam, double t_s) const {
  cv::Mat out(camera_.height, camera_.width, CV_32FC3);
  ForEachPixel(world_from_cam, t_s, [&](int u, int v, const Eigen::Vector3f& rad) {
    out.at<cv::Vec3f>(v, u) = cv::Vec3f(rad[0], rad[1], rad[2]);
  });
  return out;
}

cv::Mat SimRenderer::RenderLuminance(const Rigid3d& world_from_cam, double t_s) const {
  cv::Mat out(camera_.height, camera_.width, CV_32FC1);
  ForEachPixel(world_from_cam, t_s, [&](int u, int v, const Eigen::Vector3f& rad) {
    out.at<float>(v, u) = 0.2126f * rad[0] + 0.7152f * rad[1] + 0.0722f * rad[2];
  });
  return out;
}

bool SimRenderer::GroundPoint(const Rigid3d& world_from_cam, double u, double v,
                              Eigen::Vector3d* point) const {
  const Eigen::Vector3d ray = camera_.CamFromImg(Eigen::Vector2d(u, v)).normalized();
  const Eigen::Vector3d d = world_from_cam.rotation * ray;
  int surface;
  return world_.Intersect(world_from_cam.translation, d, point, &surface);
}

double SimRenderer::MaxPixelMotion(const Rigid3d& a, const Rigid3d& b) const {
  double best = 0;
  const Rigid3d b_cam_from_world = b.Inverse();
  for (double fu : {0.0, 0.5, 1.0}) {
    for (double fv : {0.0, 0.5, 1.0}) {
      const double u = fu * (camera_.width - 1), v = fv * (camera_.height - 1);
      Eigen::Vector3d p;
      if (!GroundPoint(a, u, v, &p)) continue;
      const Eigen::Vector3d pc = b_cam_from_world * p;
      if (pc.z() <= 1e-6) return 1e9;
      const Eigen::Vector2d q = camera_.ImgFromCam(pc);
      best = std::max(best, std::hypot(q.x() - u, q.y() - v));
    }
  }
  return best;
}

std::unique_ptr<SimTextureCache> MakeRadianceCache(const SimWorld& world, SimLight light,
                                                   double base_texel_m) {
  const SimWorld* w = &world;
  return std::make_unique<SimTextureCache>(
      [w, light](double x, double y, double fp) -> Eigen::Vector3f {
        const Albedo a = w->AlbedoAt(x, y, fp);
        return a.cwiseProduct(RadianceAt(*w, light, x, y, fp, -1));
      },
      base_texel_m);
}

// ---- RGB sensor -------------------------------------------------------------

bool SimRgbOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    *error = m;
    return false;
  };
  if (!(exposure_min_s > 0 && exposure_max_s >= exposure_min_s && exposure_max_s < 1))
    return fail("RGB exposure range must satisfy 0 < min <= max < 1 s");
  if (!(sensitivity_e_per_s > 0)) return fail("RGB sensitivity must be > 0");
  if (!(full_well_e > 10)) return fail("RGB full well must be > 10 e-");
  if (!(read_noise_e >= 0)) return fail("RGB read noise must be >= 0");
  if (!(max_gain >= 1)) return fail("RGB max gain must be >= 1");
  if (!(target_level > 0 && target_level < 1)) return fail("RGB AE target must be in (0, 1)");
  if (max_blur_samples < 1 || max_blur_samples > 64) return fail("blur samples must be in [1, 64]");
  return true;
}

SimExposure AutoExposure(const SimRgbOptions& o, double mean_radiance) {
  SimExposure e;
  const double mean = std::max(mean_radiance, 1e-9);
  // Desired exposure * gain so that the mean reaches the target level.
  const double want = o.target_level * o.full_well_e / (o.sensitivity_e_per_s * mean);
  e.exposure_s = std::clamp(want, o.exposure_min_s, o.exposure_max_s);
  e.gain = std::clamp(want / e.exposure_s, 1.0, o.max_gain);
  return e;
}

float LinearToSrgb(float v) {
  v = std::clamp(v, 0.0f, 1.0f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.0f / 2.4f) - 0.055f;
}

cv::Mat RgbSensorImage(const SimRgbOptions& o, const cv::Mat& radiance_rgb,
                       const SimExposure& exposure, uint64_t seed) {
  EVORTHO_CHECK(radiance_rgb.type() == CV_32FC3);
  cv::Mat out(radiance_rgb.rows, radiance_rgb.cols, CV_8UC3);
  const double k = o.sensitivity_e_per_s * exposure.exposure_s;
  const double scale = exposure.gain / o.full_well_e;
  // 8-bit sRGB lookup of the linear level with 4096 steps.
  static const std::vector<uint8_t> lut = [] {
    std::vector<uint8_t> t(4097);
    for (int i = 0; i <= 4096; ++i) {
      t[i] = static_cast<uint8_t>(std::lround(255.0f * LinearToSrgb(i / 4096.0f)));
    }
    return t;
  }();
  const bool parallel =
      static_cast<int64_t>(radiance_rgb.rows) * radiance_rgb.cols > kParallelPixels;
#pragma omp parallel for schedule(static) if (parallel)
  for (int r = 0; r < radiance_rgb.rows; ++r) {
    FastRng rng(seed * 0x100000001b3ULL + r);
    const cv::Vec3f* in = radiance_rgb.ptr<cv::Vec3f>(r);
    cv::Vec3b* px = out.ptr<cv::Vec3b>(r);
    for (int c = 0; c < radiance_rgb.cols; ++c) {
      for (int ch = 0; ch < 3; ++ch) {
        // Electrons, clipped at the full well before noise is read out.
        double e = rng.Poisson(std::max(0.0, in[c][ch] * k));
        e = std::min(e, o.full_well_e);
        e += o.read_noise_e * rng.Normal();
        const double level = std::clamp(e * scale, 0.0, 1.0);
        // Output BGR: channel ch (R, G, B) goes to index 2 - ch.
        px[c][2 - ch] = lut[static_cast<int>(level * 4096.0 + 0.5)];
      }
    }
  }
  return out;
}

// ---- event sensor -----------------------------------------------------------

bool SimEventOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    *error = m;
    return false;
  };
  if (!(contrast_on > 0.01 && contrast_on < 5 && contrast_off > 0.01 && contrast_off < 5))
    return fail("event contrast thresholds must be in (0.01, 5)");
  if (!(contrast_sigma >= 0 && contrast_sigma < 1)) return fail("contrast sigma must be in [0, 1)");
  if (!(refractory_s >= 0 && refractory_s < 0.1))
    return fail("refractory period must be in [0, 0.1) s");
  if (!(noise_rate_hz >= 0 && noise_rate_hz < 1000))
    return fail("noise rate must be in [0, 1000) Hz");
  if (!(log_eps > 0)) return fail("log eps must be > 0");
  return true;
}

double ContrastFromBias(double bias) { return 0.15 + 0.0025 * bias; }

SimEventSensor::SimEventSensor(int width, int height, const SimEventOptions& options, uint64_t seed)
    : width_(width), height_(height), options_(options), seed_(seed) {
  const size_t n = static_cast<size_t>(width) * height;
  reference_.assign(n, 0);
  last_log_.assign(n, 0);
  c_on_.resize(n);
  c_off_.resize(n);
  last_event_t_.assign(n, -1e9);
  FastRng rng(seed ^ 0xC0FFEE);
  for (size_t i = 0; i < n; ++i) {
    c_on_[i] = static_cast<float>(
        std::max(0.05, options.contrast_on + options.contrast_sigma * rng.Normal()));
    c_off_[i] = static_cast<float>(
        std::max(0.05, options.contrast_off + options.contrast_sigma * rng.Normal()));
  }
}

float SimEventSensor::LogOf(float luminance) const {
  return std::log(std::max(luminance, 0.0f) + static_cast<float>(options_.log_eps));
}

void SimEventSensor::Reset(const cv::Mat& lum, double t_s) {
  EVORTHO_CHECK(lum.type() == CV_32FC1 && lum.cols == width_ && lum.rows == height_);
  for (int v = 0; v < height_; ++v) {
    const float* row = lum.ptr<float>(v);
    for (int u = 0; u < width_; ++u) {
      const size_t i = static_cast<size_t>(v) * width_ + u;
      reference_[i] = last_log_[i] = LogOf(row[u]);
    }
  }
  t_prev_ = t_s;
  started_ = true;
}

void SimEventSensor::Step(const cv::Mat& lum, double t_s, std::vector<Event>* events) {
  EVORTHO_CHECK(started_ && t_s > t_prev_);
  EVORTHO_CHECK(lum.type() == CV_32FC1 && lum.cols == width_ && lum.rows == height_);
  const double t0 = t_prev_, dt = t_s - t_prev_;
  const double refr = options_.refractory_s;
  const uint64_t step = ++step_;
  std::vector<std::vector<Event>> rows(height_);
  const bool parallel = static_cast<int64_t>(width_) * height_ > kParallelPixels;
#pragma omp parallel for schedule(dynamic, 4) if (parallel)
  for (int v = 0; v < height_; ++v) {
    FastRng rng(seed_ * 0x9E3779B97F4A7C15ULL + step * 1315423911ULL + v);
    std::vector<Event>& out = rows[v];
    const float* row = lum.ptr<float>(v);
    for (int u = 0; u < width_; ++u) {
      const size_t i = static_cast<size_t>(v) * width_ + u;
      const float l0 = last_log_[i];
      const float l1 = LogOf(row[u]);
      float ref = reference_[i];
      double last_t = last_event_t_[i];
      for (int guard = 0; guard < 1000; ++guard) {
        float cross;
        int8_t pol;
        if (l1 >= ref + c_on_[i]) {
          cross = ref + c_on_[i];
          pol = 1;
        } else if (l1 <= ref - c_off_[i]) {
          cross = ref - c_off_[i];
          pol = 0;
        } else {
          break;
        }
        // Linear interpolation of the log level in time gives the crossing.
        double frac = (l1 != l0) ? (cross - l0) / static_cast<double>(l1 - l0) : 1.0;
        frac = std::clamp(frac, 0.0, 1.0);
        double tc = t0 + frac * dt;
        if (tc < last_t + refr) {
          tc = last_t + refr;   // blind during the refractory period
          if (tc > t_s) break;  // catch up in a later step
        }
        Event e;
        e.t_us = static_cast<int64_t>(std::llround(tc * 1e6));
        e.x = static_cast<uint16_t>(u);
        e.y = static_cast<uint16_t>(v);
        e.p = pol;
        out.push_back(e);
        ref = cross;
        last_t = tc;
      }
      reference_[i] = ref;
      last_event_t_[i] = last_t;
      last_log_[i] = l1;
      // Background noise: rate grows as 1/sqrt(intensity) in the dark.
      if (options_.noise_rate_hz > 0) {
        const double lumv = std::max(static_cast<double>(row[u]), 1e-9);
        const double rate =
            options_.noise_rate_hz * std::min(20.0, std::max(1.0, std::sqrt(0.1 / lumv)));
        if (rng.Uniform() < rate * dt) {
          Event e;
          e.t_us = static_cast<int64_t>(std::llround((t0 + rng.Uniform() * dt) * 1e6));
          e.x = static_cast<uint16_t>(u);
          e.y = static_cast<uint16_t>(v);
          e.p = static_cast<int8_t>(rng.Next() & 1);
          out.push_back(e);
        }
      }
    }
  }
  const size_t start = events->size();
  for (const auto& r : rows) events->insert(events->end(), r.begin(), r.end());
  std::stable_sort(events->begin() + start, events->end(),
                   [](const Event& a, const Event& b) { return a.t_us < b.t_us; });
  t_prev_ = t_s;
}

}  // namespace evortho
