// Rotation compensation of events from the gyro (prepare, before stage 4).
//
// Near turns and under motor vibration the camera rotates faster than it
// translates: at 0.3 rad/s and f = 256 px the image moves 77 px/s against
// 13 px/s from 2 m/s at 40 m, and a high-pass filter with a 160 ms time
// constant smears every edge over ~12 px. Each event is therefore moved to
// where its ray falls in the camera at the frame time,
//   x_ref = pi(R_ref_from_t * pi^-1(x)),
// with R from integrated body rates (the rotational part of contrast-
// maximisation warps: Gallego & Scaramuzza, "Accurate angular velocity
// estimation with an event camera", RA-L 2017). Translation is left alone:
// it needs depth.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "core/camera.h"
#include "events/motion_filters.h"
#include "io/event_reader.h"

namespace evortho {

// Camera orientation over time from body rates, integrated once (midpoint
// rule) from an arbitrary start; only relative rotations over short spans
// are used, so integration drift does not matter.
class GyroRotations {
 public:
  // `imu` in time order; rates are rotated into the camera by
  // `cam_from_imu` (identity when the IMU is given in the camera frame).
  // Rates are first averaged over a centred window of `smoothing_s`
  // (|H(f)| = |sinc(f W)|, zeros at multiples of 1/W): motor vibration that
  // shakes the IMU mount but not the camera (soft mounts, gimbals) would
  // otherwise be "compensated" into the events; turns are slower than 1/W.
  GyroRotations(const std::vector<ImuRateSample>& imu,
                const Eigen::Quaterniond& cam_from_imu = Eigen::Quaterniond::Identity(),
                double smoothing_s = 0.1);
  bool Covers(double t0_s, double t1_s) const;
  // Maps a direction in the camera at t_s into the camera at t_ref_s.
  Eigen::Quaterniond RefFromT(double t_ref_s, double t_s) const;

 private:
  Eigen::Quaterniond WorldFromCam(double t_s) const;
  std::vector<double> t_s_;
  std::vector<Eigen::Quaterniond> world_from_cam_;
};

struct RotationCompensationSummary {
  size_t events = 0;
  size_t left_sensor = 0;    // warped outside the sensor: dropped
  double max_angle_deg = 0;  // largest rotation from the reference time
};

// Warps events of one camera to its orientation at a reference time.
class EventRotationWarper {
 public:
  // Precomputes the ray of every pixel of `camera` (with its distortion).
  explicit EventRotationWarper(const Camera& camera);
  // Events in time order, all inside the sensor and covered by `gyro`;
  // moves them in place to the nearest pixel at t_ref_us and drops those
  // that leave the sensor. The rotation is evaluated per `bin_us`.
  RotationCompensationSummary Warp(const GyroRotations& gyro, int64_t t_ref_us,
                                   std::vector<Event>* events, int64_t bin_us = 500) const;

 private:
  Camera camera_;
  std::vector<Eigen::Vector3f> rays_;  // per pixel, row major
};

// Time measured in ground travelled ("speed-normalised time"). The events of
// a scene edge depend on the distance flown, not on the seconds: a high-pass
// filter with a fixed time constant keeps about v / (2 pi f_c) of relief, so
// frames where the UAV slows down at line ends come out as thin edge maps
// that no longer match their neighbours (the night survey's unregistered
// frames fly at 0-3.8 m/s against 6 m/s). The clock tau advances at
// rate(t) = clamp(speed(t) / reference speed, min_rate, 1 / min_rate), with
// tau = t at the frame, so a filter run on tau sees every frame as if flown
// at the reference speed.
class MotionClock {
 public:
  // Tabulates tau every `step_s` around `t_ref_s` until tau has moved
  // `tau_before_s` back and `tau_after_s` forward (or the rate bound is hit).
  MotionClock(const std::function<double(double)>& rate, double t_ref_s, double tau_before_s,
              double tau_after_s, double step_s = 0.005);
  double begin_s() const { return t_s_.front(); }  // real time of tau_ref - tau_before
  double end_s() const { return t_s_.back(); }     // real time of tau_ref + tau_after
  double TauAt(double t_s) const;                  // clamped to the table ends
  // Replaces t_us of events (time order) with tau in microseconds.
  void Apply(std::vector<Event>* events) const;

 private:
  std::vector<double> t_s_, tau_s_;
};

}  // namespace evortho
