// Simulated survey flight: a lawnmower mission with take-off and landing
// ramps, yaw turns at the line ends and motor vibration.
//
// The rig (event camera cam0 = IMU = GNSS antenna, RGB camera cam1 rigidly
// attached) is carried on a stabilised nadir gimbal whose image top points
// along the heading. Motion profiles are C2 (velocity ramps are smoothsteps,
// so acceleration is continuous and the IMU sees no spikes).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/rigid3.h"

namespace evortho {

struct SimFlightOptions {
  // Cruise height above ground, metres.
  double altitude_m = 35;
  // Cruise ground speed on the survey lines, m/s (3-9 typical).
  double speed_mps = 6;
  // Direction of the first line, degrees clockwise from grid north.
  double heading_deg = 0;
  // Length of each survey line, metres.
  double line_length_m = 60;
  // Number of survey lines (>= 1).
  int num_lines = 2;
  // Spacing between lines, metres; 0 = from side_overlap and the camera.
  double line_spacing_m = 0;
  // Target side overlap of the RGB footprint (0..0.95), used when
  // line_spacing_m == 0.
  double side_overlap = 0.7;
  // Take-off / landing: start and end height above ground, metres (the ramp
  // climbs from there to altitude_m). Negative = no ramp (start at altitude).
  double takeoff_agl_m = 2;
  // Vertical speed of the ramps, m/s.
  double climb_rate_mps = 3;
  // Duration of each speed ramp (acceleration / deceleration), seconds.
  double accel_time_s = 1.5;
  // Peak yaw rate in the turns at the line ends, deg/s (> 23 deg/s = 0.4
  // rad/s so that prepare's rotation filter has work).
  double turn_rate_dps = 45;
  // Duration of the yaw-rate ramps in turns, seconds.
  double turn_accel_time_s = 0.6;
  // Hover before the climb and after the landing, seconds.
  double hover_s = 0.5;
  // Motor vibration: roll/pitch jitter amplitude (deg) of two tones in the
  // 10-30 Hz band.
  double vibration_deg = 0.04;
  double vibration_hz_1 = 13;
  double vibration_hz_2 = 23;
  // Slow sway (wind), amplitude deg at ~0.3 Hz.
  double sway_deg = 0.3;
  // Random phases.
  uint64_t seed = 1;

  bool Check(std::string* error) const;
};

// One piece of the mission: a straight move (translation at constant yaw) or
// an in-place yaw turn, each with a smooth speed profile.
struct SimFlightSegment {
  enum Kind { kHover, kMove, kTurn } kind = kHover;
  double t0 = 0, duration = 0;
  Eigen::Vector3d p0 = Eigen::Vector3d::Zero(), p1 = Eigen::Vector3d::Zero();
  double yaw0_deg = 0, yaw1_deg = 0;
  double peak_rate = 0;  // m/s or deg/s
  double ramp_s = 0;
  std::string label;  // "takeoff", "line 0", "turn", "landing", ...
};

class SimFlight {
 public:
  // `cross_track_fov_deg`: RGB field of view across the track (for the line
  // spacing from side overlap).
  SimFlight(const SimFlightOptions& options, double cross_track_fov_deg);

  const SimFlightOptions& options() const { return options_; }
  double duration_s() const { return duration_s_; }
  double line_spacing_m() const { return line_spacing_m_; }
  const std::vector<SimFlightSegment>& segments() const { return segments_; }

  // World (grid frame, z up from the ground) from the event camera cam0.
  Rigid3d WorldFromCam0(double t_s) const;
  // Position and heading without vibration (the "plan").
  Eigen::Vector3d Position(double t_s) const;
  double YawDeg(double t_s) const;

  // Kinematics by central differences of WorldFromCam0 (h = 0.5 ms):
  // angular velocity in cam0, and linear acceleration in the world frame.
  Eigen::Vector3d AngularVelocityInCam0(double t_s) const;
  Eigen::Vector3d AccelerationInWorld(double t_s) const;
  Eigen::Vector3d VelocityInWorld(double t_s) const;

  // Bounding box of the planned track (x_min, y_min, x_max, y_max).
  Eigen::Vector4d TrackBounds() const;
  // Label of the segment at t ("line 1", "turn", "takeoff", ...).
  std::string SegmentLabel(double t_s) const;

 private:
  void Build(double cross_track_fov_deg);
  const SimFlightSegment& SegmentAt(double t_s) const;
  SimFlightOptions options_;
  std::vector<SimFlightSegment> segments_;
  double duration_s_ = 0;
  double line_spacing_m_ = 0;
  double phase_[6] = {0, 0, 0, 0, 0, 0};
};

// Smooth rest-to-rest profile over distance d with peak speed v and ramp
// time ramp: returns the travelled distance at time t (0..duration), and the
// duration through *duration.
double SmoothProfile(double d, double v, double ramp, double t, double* duration = nullptr);

}  // namespace evortho
