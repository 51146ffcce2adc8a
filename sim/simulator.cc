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
#include "sim/simulate_internal.h"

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
  f("cars", &o.cars);
  f("car_speed_min_mps", &o.car_speed_min_mps);
  f("car_speed_max_mps", &o.car_speed_max_mps);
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

// ---- small helpers ------------------------------------------------------------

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

}  // namespace

namespace sim_internal {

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

}  // namespace sim_internal

using sim_internal::LinearToSrgb8;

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
  if (cars < 0 || cars > 100000) return fail("cars must be in [0, 100000]");
  if (!(car_speed_min_mps > 0) || !(car_speed_max_mps >= car_speed_min_mps) ||
      !(car_speed_max_mps < 1000))
    return fail("car speeds must satisfy 0 < min <= max < 1000 m/s");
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
  if (!(event_max_step_px > 0.01 && event_max_step_px <= 5))
    return fail("event max step must be in (0.01, 5] px");
  if (!(event_min_rate_hz > 1 && event_max_rate_hz >= event_min_rate_hz &&
        event_max_rate_hz <= 1e5))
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
  if (!(truth_gsd_m >= 0.005 && truth_gsd_m <= 10))
    return fail("truth GSD must be in [0.005, 10] m");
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
               << (event_time_s > 0 ? events / event_time_s / 1e6 : 0.0) << " Mev/s over "
               << event_time_s << " s of event time, " << event_renders << " renders), flight "
               << flight_duration_s << " s, " << imu_samples << " IMU, " << gnss_samples
               << " GNSS, " << range_samples << " range samples; " << bytes / 1e6 << " MB in "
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

namespace {

// Point scale of the output CRS at `origin`: grid distance over ground
// distance (ENU at the origin) for 100 m steps east and north.
double GridScaleAt(const SimulatorOptions& o, const std::string& crs,
                   const Eigen::Vector3d& origin) {
  const double d = 100;
  std::vector<Eigen::Vector3d> grid = {origin + Eigen::Vector3d(-d, 0, 0),
                                       origin + Eigen::Vector3d(d, 0, 0),
                                       origin + Eigen::Vector3d(0, -d, 0),
                                       origin + Eigen::Vector3d(0, d, 0)};
  std::vector<Geodetic> geo;
  const SiteFrame utm_site(Geodetic{o.lat_deg, o.lon_deg, o.ground_height_m});
  if (EpsgFromCrs(crs) == utm_site.utm().Epsg()) {
    for (const auto& p : grid) geo.push_back(utm_site.GeodeticFromUtm(p));
  } else {
    for (const auto& p : TransformPoints(crs, "EPSG:4326", grid))
      geo.push_back(Geodetic{p.y(), p.x(), p.z()});
  }
  const SiteFrame site(geo[0]);
  const double east = (site.EnuFromGeodetic(geo[1]) - site.EnuFromGeodetic(geo[0])).norm();
  const double north = (site.EnuFromGeodetic(geo[3]) - site.EnuFromGeodetic(geo[2])).norm();
  if (!(east > 0) || !(north > 0)) throw Error("simulator: the output CRS has no scale at the origin");
  return 0.5 * (2 * d / east + 2 * d / north);
}

}  // namespace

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
  wo.cars = options_.cars;
  wo.car_speed_min_mps = options_.car_speed_min_mps;
  wo.car_speed_max_mps = options_.car_speed_max_mps;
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
  grid_scale_ = GridScaleAt(options_, crs_, origin_);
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

Eigen::Vector3d SimScene::GridFromWorld(const Eigen::Vector3d& w) const {
  return origin_ + Eigen::Vector3d(grid_scale_ * w.x(), grid_scale_ * w.y(), w.z());
}

Eigen::Vector3d SimScene::WorldFromGrid(const Eigen::Vector3d& g) const {
  const Eigen::Vector3d d = g - origin_;
  return Eigen::Vector3d(d.x() / grid_scale_, d.y() / grid_scale_, d.z());
}

Rigid3d SimScene::WorldFromCam1(double t) const {
  return flight_->WorldFromCam0(t) * SimCam1FromCam0(options_).Inverse();
}

cv::Mat SimScene::RenderTruthIntensity(double t, const Camera& camera) const {
  SimRenderer renderer(*world_, *albedo_, camera);
  return renderer.RenderLuminance(flight_->WorldFromCam0(t), t);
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

namespace {

// calib.yaml: Kalibr camchain, cam0 = events, cam1 = RGB (T_cn_cnm1).
void WriteCalibration(const SimulatorOptions& o, const std::string& out_dir) {
  const Camera cam0 = SimEventCamera(o);
  const Camera cam1 = SimRgbCamera(o);
  const Rigid3d cam1_from_cam0 = SimCam1FromCam0(o);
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

// truth/meta.json: every option, the frames, the flight and the summary.
void WriteMetaJson(const SimulatorOptions& o, const SimScene& scene,
                   const nlohmann::json& exposures, const SimulateSummary& summary,
                   const std::string& out_dir) {
  using sim_internal::AtomicText;
  const SimFlight& flight = scene.flight();
  const Eigen::Vector3d origin = scene.origin();
  nlohmann::json meta;
  meta["generator"] = "evortho simulate";
  meta["options"] = OptionsToJson(o);
  meta["crs"] = scene.crs();
  meta["epsg"] = EpsgFromCrs(scene.crs());
  meta["grid_origin"] = {origin.x(), origin.y(), origin.z()};
  meta["grid_scale"] = scene.grid_scale();
  meta["frames"] = {{"grid",
                     "x = (easting - grid_origin[0]) / grid_scale, y = (northing - grid_origin[1]) / "
                     "grid_scale, z = height - grid_origin[2] (x, y, z in ground metres)"},
                    {"imu", "cam0 (event camera) frame"},
                    {"gnss_antenna", "cam0 centre"}};
  meta["flight_segments"] = nlohmann::json::array();
  for (const SimFlightSegment& s : flight.segments()) {
    meta["flight_segments"].push_back({{"label", s.label}, {"t0", s.t0}, {"duration", s.duration}});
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

}  // namespace

// Steps: folders -> RGB frames -> clocks and sync pulses -> events -> IMU,
// GNSS, range and sync logs -> calibration -> truth rasters -> meta.json.
SimulateSummary Simulate(const SimulatorOptions& options_in, const std::string& out_dir) {
  using namespace sim_internal;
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
  const double duration = flight.duration_s();
  summary.flight_duration_s = duration;
  LogInfo("simulate", Str() << "flight " << duration << " s, " << o.flight.num_lines
                            << " lines, spacing " << flight.line_spacing_m() << " m, light "
                            << o.light << ", seed " << o.seed);

  const std::vector<double> frame_t = RgbFrameTimes(o, duration);
  const nlohmann::json exposures = WriteRgbFrames(o, scene, frame_t, out_dir);
  summary.rgb_frames = static_cast<int>(frame_t.size());
  const auto sync = SimulateSync(o.sync, SimulateClocks(o), duration, o.seed);
  WriteEventStream(o, scene, sync, frame_t, out_dir, &summary);
  WriteSensorLogs(o, scene, out_dir, &summary);
  WriteSyncFiles(o, sync, out_dir);
  WriteCalibration(o, out_dir);
  WriteTruthRasters(o, scene, out_dir);

  summary.seconds = timer.ElapsedSeconds();
  summary.bytes = FolderBytes(out_dir);
  WriteMetaJson(o, scene, exposures, summary, out_dir);
  summary.bytes = FolderBytes(out_dir);
  summary.message = summary.BriefReport();
  LogInfo("simulate", summary.message);
  return summary;
}

}  // namespace evortho
