// The simulator behind `evortho simulate`: a synchronised event + RGB + IMU +
// GNSS + range-finder flight over a known world, written as a sensor-sequence
// folder (docs/formats.md, docs/simulator.md) with its ground truth.
//
// Output (SEQ = out_dir):
//   events.h5            M3ED layout (io/events_h5.h), synchronised clock;
//                        the sync pulses as /prophesee/left/ext_trigger
//   events.raw           EVT 3.0 copy with EXT_TRIGGER (write_raw only)
//   rgb/NNNNNN.png       RGB frames (cam1), rgb/frames.csv (file,t; t = mid
//                        exposure, seconds)
//   imu.csv              t,wx,wy,wz,ax,ay,az (cam0 frame)
//   gnss.csv             t,lat,lon,alt,h_acc,v_acc (WGS84, alt = ellipsoidal)
//   range.csv            t,range_m (measured latency_s earlier)
//   calib.yaml           Kalibr camchain: cam0 = events, cam1 = RGB (T_cn_cnm1)
//   sync/<sensor>.csv    t = local time of each received sync pulse
//                        (sensors: events, rgb, imu)
//   truth/world.tif      the ideal orthophoto (day reflectance, sRGB 8 bit),
//                        the static ground without the moving cars
//   truth/dsm.tif        surface heights (float32, metres above the ground
//                        datum) when buildings > 0
//   truth/poses.csv      sensor,t,easting,northing,up,qw,qx,qy,qz
//                        world_from_camera of cam0 (sensor "events") and cam1
//                        ("rgb") at every RGB frame time, in the CRS of
//                        world.tif; up = ellipsoidal height
//   truth/cam0/NNNNNN.png  true intensity at the event camera at each RGB
//                        frame time (day reflectance luminance, sRGB 8 bit,
//                        same distorted geometry as the events);
//                        truth/cam0/frames.csv (file,t)
//   truth/event_count.png  preview: events within +-25 ms (at most the
//                        window) of a frame in the middle of the first line
//                        (white background, ON red, OFF blue)
//   truth/clocks.yaml    true offsets/drifts of the sensor clocks
//   truth/meta.json      every parameter and the summary
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "core/camera.h"
#include "core/rigid3.h"
#include "sim/camera.h"
#include "sim/flight.h"
#include "sim/sensors.h"
#include "sim/world.h"

namespace evortho {

struct SimulatorOptions {
  // Seed of everything random (world, noise, clocks).
  uint64_t seed = 1;
  // Site: WGS84 latitude/longitude (deg) of the grid origin and the
  // ellipsoidal height of the ground (m). Ignored for --world FILE (origin =
  // raster centre).
  double lat_deg = 39.9526;
  double lon_deg = -75.1910;
  double ground_height_m = 10;
  // "procedural", "checkerboard" or a GDAL raster path (projected CRS).
  std::string world = "procedural";
  // Buildings with heights (procedural world).
  int buildings = 0;
  // Moving cars on the procedural roads (flat textured rectangles, in the
  // RGB frames, the events and truth/cam0 at each render's time; not in
  // truth/world.tif, which is the static ground). Default 0: none.
  int cars = 0;
  // Car speed range, m/s (uniform).
  double car_speed_min_mps = 5;
  double car_speed_max_mps = 15;
  // Checkerboard square size (m) for world = "checkerboard".
  double checker_size_m = 1.0;
  // day | hdr | dusk | night.
  std::string light = "day";

  SimFlightOptions flight;

  // Event camera cam0: size, horizontal FoV (deg), radtan k1 k2 p1 p2.
  int event_width = 320;
  int event_height = 180;
  double event_hfov_deg = 64;
  std::array<double, 4> event_distortion{-0.03, 0.01, 0.0005, -0.0003};
  // RGB camera cam1.
  int rgb_width = 400;
  int rgb_height = 300;
  double rgb_hfov_deg = 71;
  std::array<double, 4> rgb_distortion{-0.08, 0.02, 0.0008, 0.0004};
  // cam1_from_cam0: translation (m) and rotation (roll/pitch/yaw about the
  // cam0 axes x, y, z, degrees).
  Eigen::Vector3d cam1_from_cam0_t{0.045, -0.012, 0.005};
  Eigen::Vector3d cam1_from_cam0_rpy_deg{0.6, -0.5, 0.7};

  // RGB frame rate (Hz) and sensor.
  double rgb_rate_hz = 10;
  SimRgbOptions rgb;
  // Event sensor; contrast thresholds from `bias` (0..100) unless
  // contrast_from_bias is false.
  double bias = 50;
  bool contrast_from_bias = true;
  SimEventOptions events;
  // Adaptive internal render rate of the event camera: at most
  // event_max_step_px of image motion between renders, within
  // [event_min_rate_hz, event_max_rate_hz].
  double event_max_step_px = 0.5;
  double event_min_rate_hz = 200;
  double event_max_rate_hz = 4000;
  // Events only in windows of event_window_s around every
  // event_window_every-th RGB frame (0 = the whole flight). Between windows
  // the stream has gaps.
  double event_window_s = 0;
  int event_window_every = 1;

  SimImuOptions imu;
  // "rtk", "consumer" or a sigma in metres.
  std::string gnss_noise = "rtk";
  SimRangeOptions range;
  SimSyncOptions sync;

  // truth/world.tif resolution (m/px) and margin around the covered area.
  double truth_gsd_m = 0.04;
  // Write truth/cam0 true-intensity frames.
  bool truth_frames = true;
  // Also write events.raw (Prophesee EVT 3.0, with the sync pulses as
  // EXT_TRIGGER); keeps all events in memory.
  bool write_raw = false;

  bool Check(std::string* error) const;
};

// Presets: "tiny" (seconds: 160x120 events, 200x150 RGB, one short line),
// "small" (about a minute: 2 lines, tens of frames), "survey" (hundreds of
// frames). Throws evortho::Error for an unknown name.
void ApplySimulatorPreset(const std::string& name, SimulatorOptions* options);

struct SimulateSummary {
  int rgb_frames = 0;
  int64_t events = 0;
  double flight_duration_s = 0;
  double event_time_s = 0;    // simulated event-camera time (windows)
  int64_t event_renders = 0;  // internal renders of the event camera
  int64_t imu_samples = 0, gnss_samples = 0, range_samples = 0;
  double seconds = 0;  // wall time
  int64_t bytes = 0;   // total size of the written folder
  std::string message;
  std::string BriefReport() const;
};

// Runs the simulation and writes the sequence folder (created if needed).
// Throws evortho::Error for invalid options or unwritable outputs.
SimulateSummary Simulate(const SimulatorOptions& options, const std::string& out_dir);

// The cameras the options describe (cam0 = events, cam1 = RGB).
Camera SimEventCamera(const SimulatorOptions& options);
Camera SimRgbCamera(const SimulatorOptions& options);
Rigid3d SimCam1FromCam0(const SimulatorOptions& options);

// Everything needed to render a simulated sequence again (for scoring):
// rebuilt deterministically from the options.
class SimScene {
 public:
  explicit SimScene(const SimulatorOptions& options);
  ~SimScene();
  const SimWorld& world() const { return *world_; }
  const SimFlight& flight() const { return *flight_; }
  const SimulatorOptions& options() const { return options_; }
  Rigid3d WorldFromCam0(double t_s) const { return flight_->WorldFromCam0(t_s); }
  Rigid3d WorldFromCam1(double t_s) const;
  // Grid origin in the output CRS (easting, northing, height) and the CRS.
  Eigen::Vector3d origin() const { return origin_; }
  const std::string& crs() const { return crs_; }
  // The world frame is Euclidean in ground metres; a projected CRS is not
  // (UTM: 0.9996 at the central meridian). Grid metres per ground metre at
  // the origin, and the maps between the frames (heights are not scaled).
  double grid_scale() const { return grid_scale_; }
  Eigen::Vector3d GridFromWorld(const Eigen::Vector3d& world) const;
  Eigen::Vector3d WorldFromGrid(const Eigen::Vector3d& grid) const;

  // True intensity (day reflectance luminance, linear, CV_32F, cars where
  // they are at t) seen by `camera` placed at the event camera (cam0) at t. Pass the
  // undistorted pinhole of cam0 to score undistorted reconstructions.
  cv::Mat RenderTruthIntensity(double t_s, const Camera& camera) const;

  // Radiance caches: under the options' light, and day reflectance (truth).
  const SimTextureCache& radiance() const { return radiance_ ? *radiance_ : *albedo_; }
  const SimTextureCache& truth() const { return *albedo_; }

 private:
  SimulatorOptions options_;
  std::unique_ptr<SimWorld> world_;
  std::unique_ptr<SimFlight> flight_;
  std::unique_ptr<SimTextureCache> albedo_;
  std::unique_ptr<SimTextureCache> radiance_;  // null for day light
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  double grid_scale_ = 1;
  std::string crs_;
};

// Reads the options back from SEQ/truth/meta.json (written by Simulate).
SimulatorOptions ReadSimulatorOptions(const std::string& meta_json_path);

// Convenience: true intensity of a simulated sequence at time t, 8-bit sRGB
// gray (CV_8UC1), through `camera` (nullptr = the distorted cam0).
cv::Mat RenderTruthIntensity(const std::string& seq_dir, double t_s,
                             const Camera* camera = nullptr);

}  // namespace evortho
