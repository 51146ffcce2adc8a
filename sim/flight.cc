#include "sim/flight.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/attitude.h"
#include "core/error.h"

namespace evortho {
namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
}  // namespace

bool SimFlightOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    *error = m;
    return false;
  };
  if (!(altitude_m > 1 && altitude_m < 1000)) return fail("altitude must be in (1, 1000) m");
  if (!(speed_mps > 0.1 && speed_mps < 40)) return fail("speed must be in (0.1, 40) m/s");
  if (!std::isfinite(heading_deg)) return fail("heading must be finite");
  if (!(line_length_m > 0 && line_length_m < 10000))
    return fail("line length must be in (0, 10000) m");
  if (num_lines < 1 || num_lines > 200) return fail("lines must be in [1, 200]");
  if (!(line_spacing_m >= 0)) return fail("line spacing must be >= 0");
  if (!(side_overlap >= 0 && side_overlap <= 0.95))
    return fail("side overlap must be in [0, 0.95]");
  if (takeoff_agl_m >= altitude_m) return fail("take-off height must be below the altitude");
  if (!(climb_rate_mps > 0.1)) return fail("climb rate must be > 0.1 m/s");
  if (!(accel_time_s > 0)) return fail("accel time must be > 0");
  if (!(turn_rate_dps > 1)) return fail("turn rate must be > 1 deg/s");
  if (!(turn_accel_time_s > 0)) return fail("turn accel time must be > 0");
  if (!(hover_s >= 0)) return fail("hover must be >= 0 s");
  if (!(vibration_deg >= 0 && vibration_deg < 5)) return fail("vibration must be in [0, 5) deg");
  if (!(vibration_hz_1 > 0 && vibration_hz_2 > 0)) return fail("vibration frequencies must be > 0");
  if (!(sway_deg >= 0 && sway_deg < 10)) return fail("sway must be in [0, 10) deg");
  return true;
}

double SmoothProfile(double d, double v, double ramp, double t, double* duration) {
  if (d <= 0) {
    if (duration) *duration = 0;
    return 0;
  }
  if (d < v * ramp) v = d / ramp;  // too short to reach cruise speed
  const double total = d / v + ramp;
  if (duration) *duration = total;
  t = std::clamp(t, 0.0, total);
  // Velocity ramps v * (3 tau^2 - 2 tau^3): their integral is below.
  auto ramp_dist = [&](double tt) {
    const double tau = tt / ramp;
    return v * ramp * (tau * tau * tau - 0.5 * tau * tau * tau * tau);
  };
  if (t < ramp) return ramp_dist(t);
  if (t > total - ramp) return d - ramp_dist(total - t);
  return 0.5 * v * ramp + v * (t - ramp);
}

SimFlight::SimFlight(const SimFlightOptions& options, double cross_track_fov_deg)
    : options_(options) {
  std::string error;
  if (!options_.Check(&error)) throw Error(error, "", "flight");
  std::mt19937_64 rng(options_.seed * 2654435761ULL + 3);
  std::uniform_real_distribution<double> uni(0, 2 * kPi);
  for (double& p : phase_) p = uni(rng);
  Build(cross_track_fov_deg);
}

void SimFlight::Build(double cross_track_fov_deg) {
  const SimFlightOptions& o = options_;
  const double footprint = 2 * o.altitude_m * std::tan(0.5 * cross_track_fov_deg * kDeg);
  line_spacing_m_ = o.line_spacing_m > 0 ? o.line_spacing_m : footprint * (1 - o.side_overlap);
  const double psi = o.heading_deg * kDeg;
  const Eigen::Vector3d dir(std::sin(psi), std::cos(psi), 0);
  const Eigen::Vector3d right(std::cos(psi), -std::sin(psi), 0);
  const int n = o.num_lines;
  auto line_start = [&](int i) {
    const double off = (i - 0.5 * (n - 1)) * line_spacing_m_;
    const double sign = (i % 2 == 0) ? -1 : 1;
    return Eigen::Vector3d(right * off + dir * (sign * 0.5 * o.line_length_m));
  };
  auto line_end = [&](int i) {
    const double off = (i - 0.5 * (n - 1)) * line_spacing_m_;
    const double sign = (i % 2 == 0) ? 1 : -1;
    return Eigen::Vector3d(right * off + dir * (sign * 0.5 * o.line_length_m));
  };
  double t = 0;
  Eigen::Vector3d p = line_start(0);
  double yaw = o.heading_deg;
  const double z_alt = o.altitude_m;
  const bool ramps = o.takeoff_agl_m >= 0;
  p.z() = ramps ? o.takeoff_agl_m : z_alt;
  auto add = [&](SimFlightSegment s) {
    s.t0 = t;
    if (s.kind == SimFlightSegment::kMove) {
      SmoothProfile((s.p1 - s.p0).norm(), s.peak_rate, s.ramp_s, 0, &s.duration);
    } else if (s.kind == SimFlightSegment::kTurn) {
      SmoothProfile(std::abs(s.yaw1_deg - s.yaw0_deg), s.peak_rate, s.ramp_s, 0, &s.duration);
    }
    t += s.duration;
    segments_.push_back(s);
  };
  auto hover = [&](double d, const std::string& label) {
    SimFlightSegment s;
    s.kind = SimFlightSegment::kHover;
    s.p0 = s.p1 = p;
    s.yaw0_deg = s.yaw1_deg = yaw;
    s.duration = d;
    s.label = label;
    add(s);
  };
  auto move = [&](const Eigen::Vector3d& to, double v, const std::string& label) {
    SimFlightSegment s;
    s.kind = SimFlightSegment::kMove;
    s.p0 = p;
    s.p1 = to;
    s.yaw0_deg = s.yaw1_deg = yaw;
    s.peak_rate = v;
    s.ramp_s = o.accel_time_s;
    s.label = label;
    add(s);
    p = to;
  };
  auto turn = [&](double to_deg) {
    SimFlightSegment s;
    s.kind = SimFlightSegment::kTurn;
    s.p0 = s.p1 = p;
    s.yaw0_deg = yaw;
    s.yaw1_deg = to_deg;
    s.peak_rate = o.turn_rate_dps;
    s.ramp_s = o.turn_accel_time_s;
    s.label = "turn";
    add(s);
    yaw = to_deg;
  };
  if (ramps) {
    hover(o.hover_s, "takeoff");
    move(Eigen::Vector3d(p.x(), p.y(), z_alt), o.climb_rate_mps, "takeoff");
  }
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d to = line_end(i);
    to.z() = z_alt;
    move(to, o.speed_mps, "line " + std::to_string(i));
    if (i + 1 < n) {
      // Turn towards the next line, cross over, turn into the new line.
      const double side = (i % 2 == 0) ? 90 : -90;
      turn(yaw + side);
      Eigen::Vector3d next = line_start(i + 1);
      next.z() = z_alt;
      move(next, o.speed_mps, "crossover");
      turn(yaw + side);
    }
  }
  if (ramps) {
    move(Eigen::Vector3d(p.x(), p.y(), o.takeoff_agl_m), o.climb_rate_mps, "landing");
    hover(o.hover_s, "landing");
  }
  duration_s_ = t;
}

const SimFlightSegment& SimFlight::SegmentAt(double t) const {
  auto it = std::upper_bound(segments_.begin(), segments_.end(), t,
                             [](double v, const SimFlightSegment& s) { return v < s.t0; });
  if (it == segments_.begin()) return segments_.front();
  return *(it - 1);
}

Eigen::Vector3d SimFlight::Position(double t) const {
  const SimFlightSegment& s = SegmentAt(t);
  if (s.kind != SimFlightSegment::kMove) return s.p0;
  const double d = (s.p1 - s.p0).norm();
  const double travelled = SmoothProfile(d, s.peak_rate, s.ramp_s, t - s.t0);
  return s.p0 + (s.p1 - s.p0) * (d > 0 ? travelled / d : 0);
}

double SimFlight::YawDeg(double t) const {
  const SimFlightSegment& s = SegmentAt(t);
  if (s.kind != SimFlightSegment::kTurn) return s.yaw0_deg;
  const double d = std::abs(s.yaw1_deg - s.yaw0_deg);
  const double turned = SmoothProfile(d, s.peak_rate, s.ramp_s, t - s.t0);
  return s.yaw0_deg + (s.yaw1_deg > s.yaw0_deg ? turned : -turned);
}

Rigid3d SimFlight::WorldFromCam0(double t) const {
  const SimFlightOptions& o = options_;
  const double w1 = 2 * kPi * o.vibration_hz_1, w2 = 2 * kPi * o.vibration_hz_2;
  const double ws = 2 * kPi * 0.3;
  const double a = o.vibration_deg, s = o.sway_deg;
  const double pitch_jitter = a * std::sin(w1 * t + phase_[0]) +
                              0.6 * a * std::sin(w2 * t + phase_[1]) +
                              s * std::sin(ws * t + phase_[2]);
  const double roll_jitter = a * std::sin(w1 * t * 1.07 + phase_[3]) +
                             0.6 * a * std::sin(w2 * t * 0.93 + phase_[4]) +
                             s * std::sin(ws * 0.77 * t + phase_[5]);
  const double yaw_jitter = 0.3 * a * std::sin(w2 * t * 1.11 + phase_[2]);
  Attitude att;
  att.yaw_deg = YawDeg(t) + yaw_jitter;
  att.pitch_deg = -90 + pitch_jitter;
  att.roll_deg = roll_jitter;
  const Eigen::Matrix3d r = WorldFromCamRotation(att);
  return Rigid3d(Eigen::Quaterniond(r), Position(t));
}

Eigen::Vector3d SimFlight::AngularVelocityInCam0(double t) const {
  const double h = 5e-4;
  const Eigen::Quaterniond q0 = WorldFromCam0(t - h).rotation;
  const Eigen::Quaterniond q1 = WorldFromCam0(t + h).rotation;
  // R1 = R0 * exp([w]x * 2h) with w in the body (cam0) frame.
  const Eigen::AngleAxisd aa(q0.conjugate() * q1);
  return aa.axis() * aa.angle() / (2 * h);
}

Eigen::Vector3d SimFlight::VelocityInWorld(double t) const {
  const double h = 5e-4;
  return (Position(t + h) - Position(t - h)) / (2 * h);
}

Eigen::Vector3d SimFlight::AccelerationInWorld(double t) const {
  const double h = 1e-3;
  return (Position(t + h) - 2 * Position(t) + Position(t - h)) / (h * h);
}

Eigen::Vector4d SimFlight::TrackBounds() const {
  Eigen::Vector4d b(1e30, 1e30, -1e30, -1e30);
  for (const SimFlightSegment& s : segments_) {
    for (const Eigen::Vector3d& p : {s.p0, s.p1}) {
      b[0] = std::min(b[0], p.x());
      b[1] = std::min(b[1], p.y());
      b[2] = std::max(b[2], p.x());
      b[3] = std::max(b[3], p.y());
    }
  }
  return b;
}

std::string SimFlight::SegmentLabel(double t) const { return SegmentAt(t).label; }

}  // namespace evortho
