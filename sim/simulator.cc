#include "sim/simulator.h"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/geodesy.h"
#include "core/logging.h"
#include "events/sync.h"
#include "io/event_raw.h"
#include "io/events_h5.h"
#include "io/geotiff.h"
#include "io/image_io.h"
#include "io/kalibr.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;
constexpr double kDeg = 3.14159265358979323846 / 180.0;

// ---- options <-> JSON ---------------------------------------------------

void Put(nlohmann::json& j, const char* k, const Eigen::Vector3d& v) {
  j[k] = {v.x(), v.y(), v.z()};
}
template <typename T>
void Put(nlohmann::json& j, const char* k, const T& v) {
  j[k] = v;
}
void Get(const nlohmann::json& j, const char* k, Eigen::Vector3d* v) {
  if (!j.contains(k)) return;
  const auto a = j.at(k).get<std::vector<double>>();
  if (a.size() == 3) *v = Eigen::Vector3d(a[0], a[1], a[2]);
}
template <typename T>
void Get(const nlohmann::json& j, const char* k, T* v) {
  if (j.contains(k)) *v = j.at(k).get<T>();
}

// Visits every option with (name, pointer); used for both directions.
template <typename Opt, typename F>
void VisitOptions(Opt& o, F&& f) {
  f("seed", &o.seed);
  f("lat_deg", &o.lat_deg);
  f("lon_deg", &o.lon_deg);
  f("ground_height_m", &o.ground_height_m);
  f("world", &o.world);
  f("buildings", &o.buildings);
  f("checker_size_m", &o.checker_size_m);
  f("light", &o.light);
  f("flight.altitude_m", &o.flight.altitude_m);
  f("flight.speed_mps", &o.flight.speed_mps);
  f("flight.heading_deg", &o.flight.heading_deg);
  f("flight.line_length_m", &o.flight.line_length_m);
  f("flight.num_lines", &o.flight.num_lines);
  f("flight.line_spacing_m", &o.flight.line_spacing_m);
  f("flight.side_overlap", &o.flight.side_overlap);
  f("flight.takeoff_agl_m", &o.flight.takeoff_agl_m);
  f("flight.climb_rate_mps", &o.flight.climb_rate_mps);
  f("flight.accel_time_s", &o.flight.accel_time_s);
  f("flight.turn_rate_dps", &o.flight.turn_rate_dps);
  f("flight.turn_accel_time_s", &o.flight.turn_accel_time_s);
  f("flight.hover_s", &o.flight.hover_s);
  f("flight.vibration_deg", &o.flight.vibration_deg);
  f("flight.vibration_hz_1", &o.flight.vibration_hz_1);
  f("flight.vibration_hz_2", &o.flight.vibration_hz_2);
  f("flight.sway_deg", &o.flight.sway_deg);
  f("flight.seed", &o.flight.seed);
  f("event_width", &o.event_width);
  f("event_height", &o.event_height);
  f("event_hfov_deg", &o.event_hfov_deg);
  f("event_distortion", &o.event_distortion);
  f("rgb_width", &o.rgb_width);
  f("rgb_height", &o.rgb_height);
  f("rgb_hfov_deg", &o.rgb_hfov_deg);
  f("rgb_distortion", &o.rgb_distortion);
  f("cam1_from_cam0_t", &o.cam1_from_cam0_t);
  f("cam1_from_cam0_rpy_deg", &o.cam1_from_cam0_rpy_deg);
  f("rgb_rate_hz", &o.rgb_rate_hz);
  f("rgb.exposure_min_s", &o.rgb.exposure_min_s);
  f("rgb.exposure_max_s", &o.rgb.exposure_max_s);
  f("rgb.sensitivity_e_per_s", &o.rgb.sensitivity_e_per_s);
  f("rgb.full_well_e", &o.rgb.full_well_e);
  f("rgb.read_noise_e", &o.rgb.read_noise_e);
  f("rgb.max_gain", &o.rgb.max_gain);
  f("rgb.target_level", &o.rgb.target_level);
  f("rgb.max_blur_samples", &o.rgb.max_blur_samples);
  f("bias", &o.bias);
  f("contrast_from_bias", &o.contrast_from_bias);
  f("events.contrast_on", &o.events.contrast_on);
  f("events.contrast_off", &o.events.contrast_off);
  f("events.contrast_sigma", &o.events.contrast_sigma);
  f("events.refractory_s", &o.events.refractory_s);
  f("events.noise_rate_hz", &o.events.noise_rate_hz);
  f("events.log_eps", &o.events.log_eps);
  f("event_max_step_px", &o.event_max_step_px);
  f("event_min_rate_hz", &o.event_min_rate_hz);
  f("event_max_rate_hz", &o.event_max_rate_hz);
  f("event_window_s", &o.event_window_s);
  f("event_window_every", &o.event_window_every);
  f("imu.rate_hz", &o.imu.rate_hz);
  f("imu.gyro_noise_density", &o.imu.gyro_noise_density);
  f("imu.accel_noise_density", &o.imu.accel_noise_density);
  f("imu.gyro_bias_sigma", &o.imu.gyro_bias_sigma);
  f("imu.accel_bias_sigma", &o.imu.accel_bias_sigma);
  f("gnss_noise", &o.gnss_noise);
  f("range.rate_hz", &o.range.rate_hz);
  f("range.latency_s", &o.range.latency_s);
  f("range.noise_m", &o.range.noise_m);
  f("range.max_range_m", &o.range.max_range_m);
  f("sync.period_s", &o.sync.period_s);
  f("sync.start_s", &o.sync.start_s);
  f("sync.gap_pattern", &o.sync.gap_pattern);
  f("sync.protected_slots", &o.sync.protected_slots);
  f("truth_gsd_m", &o.truth_gsd_m);
  f("truth_frames", &o.truth_frames);
  f("write_raw", &o.write_raw);
}

nlohmann::json OptionsToJson(const SimulatorOptions& options) {
  nlohmann::json j = nlohmann::json::object();
  SimulatorOptions o = options;
  VisitOptions(o, [&](const char* k, auto* v) { Put(j, k, *v); });
  return j;
}

// ---- small writers ------------------------------------------------------------

// A text file written to a temporary name and renamed by Commit().
class AtomicText {
 public:
  explicit AtomicText(std::string path)
      : path_(std::move(path)), tmp_(TemporaryPathFor(path_)), out_(tmp_) {
    if (!out_) throw Error("cannot write file", path_);
  }
  ~AtomicText() {
    if (!committed_) {
      out_.close();
      std::remove(tmp_.c_str());
    }
  }
  std::ofstream& out() { return out_; }
  void Commit() {
    out_.close();
    if (!out_) throw Error("write failed", path_);
    CommitTemporary(tmp_, path_);
    committed_ = true;
  }

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  bool committed_ = false;
};

Camera MakeCamera(int w, int h, double hfov, const std::array<double, 4>& k, int id) {
  Camera c = PinholeFromFov(w, h, hfov);
  c.camera_id = id;
  c.distortion = DistortionModel::kRadTan;
  c.coeffs = k;
  return c;
}

int64_t FolderBytes(const std::string& dir) {
  int64_t total = 0;
  std::error_code ec;
  for (auto it = fs::recursive_directory_iterator(dir, ec);
       it != fs::recursive_directory_iterator(); it.increment(ec)) {
    if (ec) break;
    if (it->is_regular_file(ec)) total += static_cast<int64_t>(it->file_size(ec));
  }
  return total;
}

std::string FrameName(int k) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.png", k);
  return buf;
}

// 8-bit sRGB gray of a linear luminance image.
cv::Mat LinearToSrgb8(const cv::Mat& lum) {
  cv::Mat out(lum.rows, lum.cols, CV_8UC1);
  for (int r = 0; r < lum.rows; ++r) {
    const float* in = lum.ptr<float>(r);
    uint8_t* o = out.ptr<uint8_t>(r);
    for (int c = 0; c < lum.cols; ++c) {
      o[c] = static_cast<uint8_t>(std::lround(255.0f * LinearToSrgb(in[c])));
    }
  }
  return out;
}

// Event windows [t0, t1) around every `every`-th frame, merged when they
// overlap; or the whole flight.
std::vector<std::pair<double, double>> EventWindows(const SimulatorOptions& o,
                                                    const std::vector<double>& frame_t,
                                                    double duration) {
  std::vector<std::pair<double, double>> w;
  if (o.event_window_s <= 0) {
    w.emplace_back(0.0, duration);
    return w;
  }
  for (size_t k = 0; k < frame_t.size(); k += o.event_window_every) {
    const double a = std::max(0.0, frame_t[k] - 0.5 * o.event_window_s);
    const double b = std::min(duration, frame_t[k] + 0.5 * o.event_window_s);
    if (!w.empty() && a <= w.back().second) {
      w.back().second = std::max(w.back().second, b);
    } else {
      w.emplace_back(a, b);
    }
  }
  return w;
}

}  // namespace

// ---- options ------------------------------------------------------------------

bool SimulatorOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    *error = m;
    return false;
  };
  if (!(lat_deg >= -84 && lat_deg <= 84 && lon_deg >= -180 && lon_deg <= 180))
    return fail("lat/lon out of range (UTM: |lat| <= 84)");
  if (!std::isfinite(ground_height_m)) return fail("ground height must be finite");
  if (world.empty()) return fail("world is empty");
  if (buildings < 0 || buildings > 10000) return fail("buildings must be in [0, 10000]");
  if (!(checker_size_m > 0)) return fail("checker size must be > 0");
  try {
    SimLightFromName(light);
  } catch (const Error& e) {
    return fail(e.message());
  }
  if (!flight.Check(error)) return false;
  if (event_width < 8 || event_height < 8 || event_width > 4096 || event_height > 4096)
    return fail("event camera size must be in [8, 4096]");
  if (rgb_width < 8 || rgb_height < 8 || rgb_width > 8192 || rgb_height > 8192)
    return fail("RGB camera size must be in [8, 8192]");
  if (!(event_hfov_deg > 5 && event_hfov_deg < 150 && rgb_hfov_deg > 5 && rgb_hfov_deg < 150))
    return fail("fields of view must be in (5, 150) deg");
  if (!(rgb_rate_hz > 0.1 && rgb_rate_hz <= 200)) return fail("RGB rate must be in (0.1, 200] Hz");
  if (!rgb.Check(error)) return false;
  if (!(bias >= 0 && bias <= 100)) return fail("bias must be in [0, 100]");
  if (!events.Check(error)) return false;
  if (!(event_max_step_px > 0.01 && event_max_step_px <= 5)) return fail("event max step must be in (0.01, 5] px");
  if (!(event_min_rate_hz > 1 && event_max_rate_hz >= event_min_rate_hz && event_max_rate_hz <= 1e5))
    return fail("event render rates must satisfy 1 < min <= max <= 1e5 Hz");
  if (!(event_window_s >= 0)) return fail("event window must be >= 0 s");
  if (event_window_every < 1) return fail("event window every must be >= 1");
  if (!imu.Check(error)) return false;
  try {
    GnssOptionsFromName(gnss_noise);
  } catch (const Error& e) {
    return fail(e.message());
  }
  if (!range.Check(error)) return false;
  if (!sync.Check(error)) return false;
  if (!(truth_gsd_m >= 0.005 && truth_gsd_m <= 10)) return fail("truth GSD must be in [0.005, 10] m");
  return true;
}

void ApplySimulatorPreset(const std::string& name, SimulatorOptions* o) {
  if (name == "tiny") {
    // Seconds: one short line at altitude, small sensors.
    o->event_width = 160;
    o->event_height = 120;
    o->rgb_width = 200;
    o->rgb_height = 150;
    o->flight.altitude_m = 30;
    o->flight.speed_mps = 5;
    o->flight.num_lines = 1;
    o->flight.line_length_m = 14;
    o->flight.takeoff_agl_m = -1;  // no ramps
    o->flight.hover_s = 0;
    o->rgb_rate_hz = 10;
    o->event_window_s = 0;
    o->truth_gsd_m = 0.1;
  } else if (name == "small") {
    // About a minute: take-off from 12 m, 2 lines with a turn, landing.
    o->event_width = 320;
    o->event_height = 180;
    o->rgb_width = 400;
    o->rgb_height = 300;
    o->flight.altitude_m = 35;
    o->flight.speed_mps = 6;
    o->flight.num_lines = 2;
    o->flight.line_length_m = 50;
    o->flight.takeoff_agl_m = 12;
    o->flight.climb_rate_mps = 4;
    o->rgb_rate_hz = 3;
    o->event_window_s = 0.04;
    o->event_window_every = 1;
    o->truth_gsd_m = 0.05;
  } else if (name == "survey") {
    // Hundreds of frames: 4 lines of 120 m from a 2 m take-off.
    o->event_width = 320;
    o->event_height = 180;
    o->rgb_width = 512;
    o->rgb_height = 384;
    o->flight.altitude_m = 38;
    o->flight.speed_mps = 6;
    o->flight.num_lines = 4;
    o->flight.line_length_m = 120;
    o->flight.takeoff_agl_m = 2;
    o->flight.climb_rate_mps = 4;
    o->rgb_rate_hz = 3;
    // Events over the whole flight: reconstruction needs history on both
    // sides of a frame (30 ms windows gave bare edge maps that never
    // registered). About 10 min and 350 MB on 2 cores.
    o->event_window_s = 0;
    o->event_window_every = 1;
    o->truth_gsd_m = 0.05;
    o->buildings = std::max(o->buildings, 8);
  } else {
    throw Error("unknown preset '" + name + "' (tiny|small|survey)", "", "--preset");
  }
}

std::string SimulateSummary::BriefReport() const {
  return Str() << rgb_frames << " RGB frames, " << events << " events ("
               << (event_time_s > 0 ? events / event_time_s / 1e6 : 0.0)
               << " Mev/s over " << event_time_s << " s of event time, "
               << event_renders << " renders), flight " << flight_duration_s
               << " s, " << imu_samples << " IMU, " << gnss_samples << " GNSS, "
               << range_samples << " range samples; " << bytes / 1e6 << " MB in "
               << seconds << " s";
}

Camera SimEventCamera(const SimulatorOptions& o) {
  return MakeCamera(o.event_width, o.event_height, o.event_hfov_deg, o.event_distortion, 0);
}
Camera SimRgbCamera(const SimulatorOptions& o) {
  return MakeCamera(o.rgb_width, o.rgb_height, o.rgb_hfov_deg, o.rgb_distortion, 1);
}
Rigid3d SimCam1FromCam0(const SimulatorOptions& o) {
  const Eigen::Vector3d& a = o.cam1_from_cam0_rpy_deg;
  const Eigen::Quaterniond q = Eigen::AngleAxisd(a.z() * kDeg, Eigen::Vector3d::UnitZ()) *
                               Eigen::AngleAxisd(a.y() * kDeg, Eigen::Vector3d::UnitY()) *
                               Eigen::AngleAxisd(a.x() * kDeg, Eigen::Vector3d::UnitX());
  return Rigid3d(q, o.cam1_from_cam0_t);
}

// ---- scene --------------------------------------------------------------------

SimScene::SimScene(const SimulatorOptions& options) : options_(options) {
  std::string error;
  if (!options_.Check(&error)) throw Error("simulator options: " + error);
  const Camera rgb = SimRgbCamera(options_);
  options_.flight.seed = options_.seed;  // one seed for everything
  flight_ = std::make_unique<SimFlight>(options_.flight, rgb.HorizontalFovDeg());
  // Features over the track plus the camera footprint and a margin.
  const Eigen::Vector4d b = flight_->TrackBounds();
  const double margin = options_.flight.altitude_m * 1.2 + 20;
  SimWorldOptions wo;
  wo.kind = options_.world;
  wo.seed = options_.seed;
  wo.x_min = b[0] - margin;
  wo.y_min = b[1] - margin;
  wo.x_max = b[2] + margin;
  wo.y_max = b[3] + margin;
  wo.buildings = options_.buildings;
  wo.checker_size_m = options_.checker_size_m;
  world_ = std::make_unique<SimWorld>(wo);
  if (!world_->raster_crs().empty()) {
    crs_ = world_->raster_crs();
    origin_ = Eigen::Vector3d(world_->raster_origin().x(), world_->raster_origin().y(),
                              options_.ground_height_m);
  } else {
    const SiteFrame site(Geodetic{options_.lat_deg, options_.lon_deg, options_.ground_height_m});
    crs_ = CrsFromEpsg(site.utm().Epsg());
    origin_ = site.UtmFromGeodetic(site.origin());
  }
  // Finest footprint: lowest height over the finest camera.
  const double min_h = options_.flight.takeoff_agl_m >= 0
                           ? std::max(0.5, options_.flight.takeoff_agl_m)
                           : options_.flight.altitude_m;
  const double fx = std::max(SimEventCamera(options_).fx, rgb.fx);
  const double base_texel = std::max(0.003, 0.7 * min_h / fx);
  albedo_ = MakeRadianceCache(*world_, SimLight::kDay, base_texel);
  const SimLight light = SimLightFromName(options_.light);
  if (light != SimLight::kDay) radiance_ = MakeRadianceCache(*world_, light, base_texel);
}

SimScene::~SimScene() = default;

Rigid3d SimScene::WorldFromCam1(double t) const {
  return flight_->WorldFromCam0(t) * SimCam1FromCam0(options_).Inverse();
}

cv::Mat SimScene::RenderTruthIntensity(double t, const Camera& camera) const {
  SimRenderer renderer(*world_, *albedo_, camera);
  return renderer.RenderLuminance(flight_->WorldFromCam0(t));
}

SimulatorOptions ReadSimulatorOptions(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("cannot open simulator metadata", path);
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw Error(std::string("invalid JSON: ") + e.what(), path);
  }
  if (!j.contains("options") || !j["options"].is_object()) {
    throw Error("missing 'options' object", path, "options");
  }
  SimulatorOptions o;
  const nlohmann::json& jo = j["options"];
  VisitOptions(o, [&](const char* k, auto* v) {
    try {
      Get(jo, k, v);
    } catch (const std::exception& e) {
      throw Error(std::string("bad value: ") + e.what(), path, std::string("options.") + k);
    }
  });
  return o;
}

cv::Mat RenderTruthIntensity(const std::string& seq_dir, double t_s, const Camera* camera) {
  const SimulatorOptions o = ReadSimulatorOptions(seq_dir + "/truth/meta.json");
  SimScene scene(o);
  const Camera cam = camera ? *camera : SimEventCamera(o);
  return LinearToSrgb8(scene.RenderTruthIntensity(t_s, cam));
}

// ---- the simulation -----------------------------------------------------------------

SimulateSummary Simulate(const SimulatorOptions& options_in, const std::string& out_dir) {
  Timer timer;
  SimulateSummary summary;
  SimulatorOptions o = options_in;
  if (o.contrast_from_bias) {
    o.events.contrast_on = o.events.contrast_off = ContrastFromBias(o.bias);
  }
  std::string error;
  if (!o.Check(&error)) throw Error("simulator options: " + error);
  std::error_code ec;
  for (const char* sub : {"", "/rgb", "/sync", "/truth", "/truth/cam0"}) {
    fs::create_directories(out_dir + sub, ec);
    if (ec) throw Error("cannot create folder: " + ec.message(), out_dir + sub);
  }

  SimScene scene(o);
  const SimFlight& flight = scene.flight();
  const SimWorld& world = scene.world();
  const Camera cam0 = SimEventCamera(o);
  const Camera cam1 = SimRgbCamera(o);
  const Rigid3d cam1_from_cam0 = SimCam1FromCam0(o);
  const Rigid3d cam0_from_cam1 = cam1_from_cam0.Inverse();
  const double duration = flight.duration_s();
  summary.flight_duration_s = duration;
  LogInfo("simulate", Str() << "flight " << duration << " s, " << o.flight.num_lines
                            << " lines, spacing " << flight.line_spacing_m() << " m, light "
                            << o.light << ", seed " << o.seed);

  SimRenderer rgb_renderer(world, scene.radiance(), cam1);
  SimRenderer ev_renderer(world, scene.radiance(), cam0);
  SimRenderer truth_renderer(world, scene.truth(), cam0);

  // Poses are written in the output CRS: grid + origin.
  const Eigen::Vector3d origin = scene.origin();
  auto pose_row = [&](std::ostream& out, const char* sensor, double t, const Rigid3d& w) {
    const Eigen::Vector3d p = w.translation + origin;
    const Eigen::Quaterniond q = w.rotation.normalized();
    char buf[256];
    std::snprintf(buf, sizeof(buf), "%s,%.6f,%.4f,%.4f,%.4f,%.9f,%.9f,%.9f,%.9f\n", sensor, t,
                  p.x(), p.y(), p.z(), q.w(), q.x(), q.y(), q.z());
    out << buf;
  };

  // ---- RGB frames (and the truth at the event camera) ----
  std::vector<double> frame_t;
  for (int k = 0;; ++k) {
    const double t = 0.5 / o.rgb_rate_hz + k / o.rgb_rate_hz;
    if (t > duration - 0.5 * o.rgb.exposure_max_s) break;
    frame_t.push_back(t);
  }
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
      const cv::Mat first =
          rgb_renderer.RenderLuminance(flight.WorldFromCam0(frame_t.empty() ? 0 : frame_t[0]) *
                                       cam0_from_cam1);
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
      const int n = std::clamp(static_cast<int>(std::ceil(2 * blur_px)), 1,
                               o.rgb.max_blur_samples);
      cv::Mat acc = cv::Mat::zeros(cam1.height, cam1.width, CV_32FC3);
      for (int s = 0; s < n; ++s) {
        const double ts = n == 1 ? t : ta + (tb - ta) * s / (n - 1);
        acc += rgb_renderer.RenderRgb(flight.WorldFromCam0(ts) * cam0_from_cam1);
      }
      acc *= 1.0 / n;
      const cv::Mat img = RgbSensorImage(o.rgb, acc, exposure, o.seed * 1000003ULL + k);
      const std::string name = FrameName(static_cast<int>(k));
      WriteImageAtomic(out_dir + "/rgb/" + name, img);
      char tbuf[64];
      std::snprintf(tbuf, sizeof(tbuf), "%.6f", t);
      frames_csv.out() << name << "," << tbuf << "\n";
      exposures.push_back({{"file", name}, {"t", t}, {"exposure_s", exposure.exposure_s},
                           {"gain", exposure.gain}, {"blur_samples", n}, {"blur_px", blur_px}});
      const Rigid3d w0 = flight.WorldFromCam0(t);
      pose_row(poses_csv.out(), "events", t, w0);
      pose_row(poses_csv.out(), "rgb", t, w0 * cam0_from_cam1);
      if (o.truth_frames) {
        const cv::Mat truth = truth_renderer.RenderLuminance(w0);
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
  summary.rgb_frames = static_cast<int>(frame_t.size());

  // ---- sync pulses on each sensor's clock ----
  std::vector<SimClock> clocks;
  {
    std::mt19937_64 rng(o.seed * 4099 + 1);
    std::uniform_real_distribution<double> off(-3, 3), drift(-40, 40);
    // The event camera's clock is the synchronised clock (the reference of
    // `evortho sync`), so a synchronised copy lands on the clock of the main
    // files; the other sensors have their own offset, drift and jitter.
    for (const char* s : {"events", "rgb", "imu"}) {
      SimClock c;
      c.sensor = s;
      const bool reference = std::string(s) == "events";
      c.offset_s = reference ? 0.0 : off(rng);
      c.drift_ppm = reference ? 0.0 : drift(rng);
      c.jitter_s = reference ? 1e-6 : (std::string(s) == "imu" ? 5e-5 : 2e-5);
      clocks.push_back(c);
    }
  }
  const auto sync = SimulateSync(o.sync, clocks, duration, o.seed);
  // ---- events ----
  {
    EventsH5Writer writer(out_dir + "/events.h5", EventGeometry{cam0.width, cam0.height});
    // The event camera records the sync pulses as external triggers on its
    // own clock, which is the synchronised clock.
    std::vector<Trigger> triggers;
    for (const SimSyncRecord& rec : sync) {
      if (rec.clock.sensor != "events") continue;
      for (double t : rec.local_t_s) {
        Trigger tr;
        tr.t_us = static_cast<int64_t>(std::llround(t * 1e6));
        tr.value = 1;
        tr.id = 0;
        triggers.push_back(tr);
      }
    }
    writer.AddTriggers(triggers);
    std::vector<Event> all_events;  // only for write_raw
    SimEventSensor sensor(cam0.width, cam0.height, o.events, o.seed * 7 + 3);
    const auto windows = EventWindows(o, frame_t, duration);
    double total = 0;
    for (const auto& w : windows) total += w.second - w.first;
    summary.event_time_s = total;
    ProgressCounter progress("simulate events", static_cast<int64_t>(std::ceil(total * 1000)));
    std::vector<Event> buffer;
    int64_t done_ms = 0;
    double simulated = 0;
    // Preview: event counts within +-25 ms of a frame in the middle of the
    // first survey line (one that has an event window).
    double preview_t = -1;
    {
      double line_mid = 0.5 * duration;
      for (const SimFlightSegment& seg : flight.segments()) {
        if (seg.label == "line 0") {
          line_mid = seg.t0 + 0.5 * seg.duration;
          break;
        }
      }
      double best = 1e30;
      for (size_t k = 0; k < frame_t.size(); ++k) {
        if (o.event_window_s > 0 && k % o.event_window_every != 0) continue;
        if (std::abs(frame_t[k] - line_mid) < best) {
          best = std::abs(frame_t[k] - line_mid);
          preview_t = frame_t[k];
        }
      }
    }
    const double preview_half = std::min(0.025, o.event_window_s > 0 ? 0.5 * o.event_window_s : 0.025);
    cv::Mat count_on = cv::Mat::zeros(cam0.height, cam0.width, CV_32F);
    cv::Mat count_off = cv::Mat::zeros(cam0.height, cam0.width, CV_32F);
    auto accumulate_preview = [&](const std::vector<Event>& ev) {
      const int64_t a = static_cast<int64_t>(std::llround((preview_t - preview_half) * 1e6));
      const int64_t b = static_cast<int64_t>(std::llround((preview_t + preview_half) * 1e6));
      for (const Event& e : ev) {
        if (e.t_us < a || e.t_us >= b) continue;
        (e.p ? count_on : count_off).at<float>(e.y, e.x) += 1;
      }
    };
    for (const auto& w : windows) {
      double t = w.first;
      Rigid3d pose = flight.WorldFromCam0(t);
      sensor.Reset(ev_renderer.RenderLuminance(pose), t);
      ++summary.event_renders;
      while (t < w.second - 1e-9) {
        ThrowIfCancelled();
        // Adaptive step: at most event_max_step_px of image motion.
        const double probe = 1.0 / o.event_max_rate_hz;
        const double motion =
            ev_renderer.MaxPixelMotion(pose, flight.WorldFromCam0(t + probe)) / probe;
        double dt = motion > 0 ? o.event_max_step_px / motion : 1.0 / o.event_min_rate_hz;
        dt = std::clamp(dt, 1.0 / o.event_max_rate_hz, 1.0 / o.event_min_rate_hz);
        const double t_next = std::min(w.second, t + dt);
        pose = flight.WorldFromCam0(t_next);
        sensor.Step(ev_renderer.RenderLuminance(pose), t_next, &buffer);
        ++summary.event_renders;
        simulated += t_next - t;
        t = t_next;
        if (buffer.size() > (1u << 20)) {
          accumulate_preview(buffer);
          if (o.write_raw) all_events.insert(all_events.end(), buffer.begin(), buffer.end());
          writer.Append(buffer);
          summary.events += static_cast<int64_t>(buffer.size());
          buffer.clear();
        }
        const int64_t ms = static_cast<int64_t>(simulated * 1000);
        if (ms > done_ms) {
          progress.Step(ms - done_ms);
          done_ms = ms;
        }
      }
    }
    accumulate_preview(buffer);
    if (o.write_raw) all_events.insert(all_events.end(), buffer.begin(), buffer.end());
    writer.Append(buffer);
    summary.events += static_cast<int64_t>(buffer.size());
    writer.Close();
    if (o.write_raw) {
      RawWriterOptions ro;
      ro.geometry = EventGeometry{cam0.width, cam0.height};
      WriteEvt3(out_dir + "/events.raw", all_events, triggers, ro);
      LogInfo("simulate", Str() << "events.raw (EVT 3.0): " << all_events.size() << " events, "
                                << triggers.size() << " triggers");
    }
    if (preview_t >= 0) {
      // Scaled at the 95th percentile of the non-zero counts.
      std::vector<float> all;
      for (const cv::Mat* m : {&count_on, &count_off}) {
        for (int r = 0; r < m->rows; ++r) {
          for (int c = 0; c < m->cols; ++c) {
            if (m->at<float>(r, c) > 0) all.push_back(m->at<float>(r, c));
          }
        }
      }
      float scale = 1;
      if (!all.empty()) {
        std::nth_element(all.begin(), all.begin() + all.size() * 95 / 100, all.end());
        scale = std::max(1.0f, all[all.size() * 95 / 100]);
      }
      cv::Mat img(cam0.height, cam0.width, CV_8UC3);
      for (int r = 0; r < img.rows; ++r) {
        for (int c = 0; c < img.cols; ++c) {
          // White background, ON towards red, OFF towards blue.
          const float a = std::min(1.0f, count_on.at<float>(r, c) / scale);
          const float b = std::min(1.0f, count_off.at<float>(r, c) / scale);
          img.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<uint8_t>(255 * (1 - a)),
                                              static_cast<uint8_t>(255 * (1 - a) * (1 - b)),
                                              static_cast<uint8_t>(255 * (1 - b)));
        }
      }
      WriteImageAtomic(out_dir + "/truth/event_count.png", img);
      LogInfo("simulate", Str() << "truth/event_count.png: events within +-" << preview_half * 1e3
                                << " ms of t = " << preview_t << " s");
    }
    progress.Finish();
  }

  // ---- IMU, GNSS, range ----
  const auto imu = SimulateImu(flight, o.imu, 0, duration, o.seed);
  {
    AtomicText f(out_dir + "/imu.csv");
    f.out() << "t,wx,wy,wz,ax,ay,az\n";
    char buf[256];
    for (const SimImuSample& s : imu) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.7f,%.7f,%.7f,%.6f,%.6f,%.6f\n", s.t_s, s.gyro.x(),
                    s.gyro.y(), s.gyro.z(), s.accel.x(), s.accel.y(), s.accel.z());
      f.out() << buf;
    }
    f.Commit();
  }
  const SimGnssOptions gnss_options = [&] {
    SimGnssOptions g = GnssOptionsFromName(o.gnss_noise);
    return g;
  }();
  const auto gnss = SimulateGnss(flight, gnss_options, 0, duration, o.seed);
  {
    // Grid -> WGS84: exact UTM inverse (procedural) or the raster's CRS.
    std::vector<Eigen::Vector3d> pts;
    for (const SimGnssSample& s : gnss) pts.push_back(s.measured + origin);
    std::vector<Eigen::Vector3d> lonlat;
    if (world.raster_crs().empty()) {
      const SiteFrame site(Geodetic{o.lat_deg, o.lon_deg, o.ground_height_m});
      for (const auto& p : pts) {
        const Geodetic g = site.GeodeticFromUtm(p);
        lonlat.emplace_back(g.lon_deg, g.lat_deg, g.alt_m);
      }
    } else {
      lonlat = TransformPoints(scene.crs(), "EPSG:4326", pts);
    }
    AtomicText f(out_dir + "/gnss.csv");
    f.out() << "t,lat,lon,alt,h_acc,v_acc\n";
    char buf[256];
    for (size_t i = 0; i < gnss.size(); ++i) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.10f,%.10f,%.4f,%.4f,%.4f\n", gnss[i].t_s,
                    lonlat[i].y(), lonlat[i].x(), lonlat[i].z(), gnss_options.sigma_h_m,
                    gnss_options.sigma_v_m);
      f.out() << buf;
    }
    f.Commit();
  }
  const auto range = SimulateRange(flight, world, o.range, 0, duration, o.seed);
  {
    AtomicText f(out_dir + "/range.csv");
    f.out() << "t,range_m\n";
    char buf[64];
    for (const SimRangeSample& s : range) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.4f\n", s.t_s, s.range_m);
      f.out() << buf;
    }
    f.Commit();
  }
  summary.imu_samples = static_cast<int64_t>(imu.size());
  summary.gnss_samples = static_cast<int64_t>(gnss.size());
  summary.range_samples = static_cast<int64_t>(range.size());

  for (const SimSyncRecord& rec : sync) {
    AtomicText f(out_dir + "/sync/" + rec.clock.sensor + ".csv");
    f.out() << "t\n";
    char buf[64];
    for (double t : rec.local_t_s) {
      std::snprintf(buf, sizeof(buf), "%.7f\n", t);
      f.out() << buf;
    }
    f.Commit();
  }
  {
    AtomicText f(out_dir + "/truth/clocks.yaml");
    f.out() << "# local_t = offset_s + (1 + drift_ppm * 1e-6) * t + N(0, jitter_s)\n"
            << "# t = the synchronised clock of events.h5 and the CSVs (seconds)\n"
            << "sync:\n  period_s: " << o.sync.period_s << "\n  anchor_t_s: " << o.sync.start_s
            << "\n  gap_pattern: [";
    const std::vector<int>& pat = o.sync.gap_pattern.empty() ? kDefaultSyncGapPattern
                                                             : o.sync.gap_pattern;
    for (size_t i = 0; i < pat.size(); ++i) f.out() << (i ? ", " : "") << pat[i];
    f.out() << "]\nsensors:\n";
    for (const SimSyncRecord& rec : sync) {
      char buf[512];
      std::snprintf(buf, sizeof(buf),
                    "  %s:\n    offset_s: %.9f\n    drift_ppm: %.6f\n    jitter_s: %.3g\n"
                    "    lost_probability: %.4g\n    pulses_emitted: %lld\n"
                    "    pulses_recorded: %zu\n",
                    rec.clock.sensor.c_str(), rec.clock.offset_s, rec.clock.drift_ppm,
                    rec.clock.jitter_s, rec.clock.lost_probability,
                    static_cast<long long>(rec.emitted), rec.local_t_s.size());
      f.out() << buf;
    }
    f.Commit();
  }

  // ---- calibration ----
  {
    KalibrCamera k0;
    k0.name = "cam0";
    k0.camera = cam0;
    k0.rostopic = "/prophesee/left/events";
    KalibrCamera k1;
    k1.name = "cam1";
    k1.camera = cam1;
    k1.cn_from_cnm1 = cam1_from_cam0;
    k1.rostopic = "/rgb/image_raw";
    WriteKalibrCamchain(out_dir + "/calib.yaml", {k0, k1});
  }

  // ---- truth/world.tif (and dsm.tif) ----
  {
    const Eigen::Vector4d b = flight.TrackBounds();
    const double half_w = o.flight.altitude_m * std::tan(0.5 * o.rgb_hfov_deg * kDeg) * 1.2 + 5;
    const double gsd = o.truth_gsd_m;
    const double x0 = std::floor((b[0] - half_w) / gsd) * gsd;
    const double y1 = std::ceil((b[3] + half_w) / gsd) * gsd;
    const int width = static_cast<int>(std::ceil((b[2] + half_w - x0) / gsd));
    const int height = static_cast<int>(std::ceil((y1 - (b[1] - half_w)) / gsd));
    const GeoTransform gt{x0 + origin.x(), gsd, 0, y1 + origin.y(), 0, -gsd};
    GeoTiffWriterOptions wopt;
    wopt.alpha = false;
    wopt.overview_factors = {2, 4, 8};
    GeoTiffWriter tif(out_dir + "/truth/world.tif", width, height, 3, CV_8U, gt, scene.crs(),
                      wopt);
    const bool dsm = o.buildings > 0;
    std::unique_ptr<GeoTiffWriter> dsm_tif;
    if (dsm) {
      GeoTiffWriterOptions dopt;
      dopt.alpha = false;
      dsm_tif = std::make_unique<GeoTiffWriter>(out_dir + "/truth/dsm.tif", width, height, 1,
                                                CV_32F, gt, scene.crs(), dopt);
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
            const double x = x0 + (tx * tile + c + 0.5) * gsd;
            const double y = y1 - (ty * tile + r + 0.5) * gsd;
            const Albedo a = world.AlbedoAt(x, y, gsd);
            block.at<cv::Vec3b>(r, c) =
                cv::Vec3b(static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[2]))),
                          static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[1]))),
                          static_cast<uint8_t>(std::lround(255 * LinearToSrgb(a[0]))));
            if (dsm) dsm_block.at<float>(r, c) = static_cast<float>(world.HeightAt(x, y) + origin.z());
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
    LogInfo("simulate", Str() << "truth/world.tif " << width << "x" << height << " px at "
                              << gsd << " m/px");
  }

  summary.seconds = timer.ElapsedSeconds();
  summary.bytes = FolderBytes(out_dir);
  // ---- meta.json ----
  {
    nlohmann::json meta;
    meta["generator"] = "evortho simulate";
    meta["options"] = OptionsToJson(o);
    meta["crs"] = scene.crs();
    meta["epsg"] = EpsgFromCrs(scene.crs());
    meta["grid_origin"] = {origin.x(), origin.y(), origin.z()};
    meta["frames"] = {
        {"grid", "x = easting - grid_origin[0], y = northing - grid_origin[1], "
                 "z = height - grid_origin[2]"},
        {"imu", "cam0 (event camera) frame"},
        {"gnss_antenna", "cam0 centre"}};
    meta["flight_segments"] = nlohmann::json::array();
    for (const SimFlightSegment& s : flight.segments()) {
      meta["flight_segments"].push_back(
          {{"label", s.label}, {"t0", s.t0}, {"duration", s.duration}});
    }
    meta["line_spacing_m"] = flight.line_spacing_m();
    meta["contrast_on"] = o.events.contrast_on;
    meta["contrast_off"] = o.events.contrast_off;
    meta["rgb_exposures"] = exposures;
    meta["summary"] = {{"rgb_frames", summary.rgb_frames},
                       {"events", summary.events},
                       {"event_time_s", summary.event_time_s},
                       {"event_renders", summary.event_renders},
                       {"flight_duration_s", summary.flight_duration_s},
                       {"imu_samples", summary.imu_samples},
                       {"gnss_samples", summary.gnss_samples},
                       {"range_samples", summary.range_samples},
                       {"seconds", summary.seconds}};
    AtomicText f(out_dir + "/truth/meta.json");
    f.out() << meta.dump(2) << "\n";
    f.Commit();
  }
  summary.bytes = FolderBytes(out_dir);
  summary.message = summary.BriefReport();
  LogInfo("simulate", summary.message);
  return summary;
}

}  // namespace evortho
