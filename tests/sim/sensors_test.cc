// Simulated flight and auxiliary sensors against independent facts: GNSS
// error statistics vs the requested sigma, gyro integration vs the true
// rotation, specific force vs gravity, the sync pattern recovered by the
// sync engineer's slot assignment and clock fit, flight-plan features that
// prepare's filters rely on.
#include <algorithm>
#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"
#include "events/motion_filters.h"
#include "events/sync.h"
#include "sim/flight.h"
#include "sim/sensors.h"
#include "sim/world.h"

namespace evortho {
namespace {

SimFlightOptions TestFlight() {
  SimFlightOptions o;
  o.altitude_m = 35;
  o.speed_mps = 6;
  o.num_lines = 2;
  o.line_length_m = 40;
  o.takeoff_agl_m = 2;
  return o;
}

TEST(SimFlight, PlanHasRampsTurnsAndVibration) {
  const SimFlight flight(TestFlight(), 71);
  // Spacing from 70 % side overlap of a 71 deg footprint at 35 m.
  EXPECT_NEAR(flight.line_spacing_m(), 2 * 35 * std::tan(35.5 * M_PI / 180) * 0.3, 1e-9);
  // Starts and ends below 20 m AGL (for the altitude filter).
  EXPECT_NEAR(flight.WorldFromCam0(0).translation.z(), 2, 1e-9);
  EXPECT_NEAR(flight.WorldFromCam0(flight.duration_s()).translation.z(), 2, 1e-9);
  // Peak rate in turns above 0.4 rad/s; on the lines well below.
  double max_turn = 0, max_line = 0;
  for (double t = 0; t < flight.duration_s(); t += 0.01) {
    const double w = flight.AngularVelocityInCam0(t).norm();
    const std::string label = flight.SegmentLabel(t);
    if (label == "turn") max_turn = std::max(max_turn, w);
    if (label.rfind("line", 0) == 0) max_line = std::max(max_line, w);
  }
  EXPECT_GT(max_turn, 0.4);
  EXPECT_LT(max_line, 0.2);
  EXPECT_GT(max_line, 0.01);  // vibration is there
  // Cruise speed reached on a line.
  double vmax = 0;
  for (double t = 0; t < flight.duration_s(); t += 0.05) {
    vmax = std::max(vmax, flight.VelocityInWorld(t).head<2>().norm());
  }
  EXPECT_NEAR(vmax, 6, 0.05);
}

TEST(SimFlight, SmoothProfileReachesDistanceWithContinuousSpeed) {
  double duration = 0;
  EXPECT_DOUBLE_EQ(SmoothProfile(30, 5, 2, 1e9, &duration), 30);
  EXPECT_NEAR(duration, 30.0 / 5 + 2, 1e-12);
  const double h = 1e-4;
  double last_v = 0;
  for (double t = h; t < duration - h; t += 0.01) {
    const double v = (SmoothProfile(30, 5, 2, t + h) - SmoothProfile(30, 5, 2, t - h)) / (2 * h);
    EXPECT_LE(v, 5 + 1e-6);
    EXPECT_LT(std::abs(v - last_v), 0.05);  // no jumps
    last_v = v;
  }
}

TEST(SimImu, GyroIntegratesToTheTrueRotationAndAccelSeesGravity) {
  const SimFlight flight(TestFlight(), 71);
  SimImuOptions o;
  o.gyro_noise_density = o.accel_noise_density = 0;
  o.gyro_bias_sigma = o.accel_bias_sigma = 0;
  // The mount vibration is rotation the cameras do not share: off here.
  o.vibration_deg = 0;
  // Across the first turn.
  double t0 = -1, t1 = -1;
  for (const SimFlightSegment& s : flight.segments()) {
    if (s.label == "turn" && t0 < 0) {
      t0 = s.t0 - 0.5;
      t1 = s.t0 + s.duration + 0.5;
    }
  }
  ASSERT_GT(t0, 0);
  const auto imu = SimulateImu(flight, o, t0, t1, 1);
  Eigen::Quaterniond q = flight.WorldFromCam0(t0).rotation;
  for (size_t i = 0; i + 1 < imu.size(); ++i) {
    // Midpoint rule on the body rates.
    const Eigen::Vector3d w = 0.5 * (imu[i].gyro + imu[i + 1].gyro);
    const double dt = imu[i + 1].t_s - imu[i].t_s;
    const double angle = w.norm() * dt;
    if (angle > 0) q = q * Eigen::Quaterniond(Eigen::AngleAxisd(angle, w.normalized()));
  }
  const Eigen::Quaterniond truth = flight.WorldFromCam0(imu.back().t_s).rotation;
  EXPECT_LT(q.angularDistance(truth) * 180 / M_PI, 0.05);
  EXPECT_GT(flight.WorldFromCam0(t0).rotation.angularDistance(truth) * 180 / M_PI, 80);
  // Hovering: specific force = g upwards = -z of the nadir camera.
  const auto hover = SimulateImu(flight, o, 0.1, 0.2, 1);
  for (const auto& s : hover) {
    EXPECT_NEAR(s.accel.z(), -kSimGravity, 0.02);
    EXPECT_NEAR(s.accel.head<2>().norm(), 0, 0.2);
  }
}

TEST(SimImu, MountVibrationHasItsAmplitudeAndFrequencies) {
  const SimFlight flight(TestFlight(), 71);
  SimImuOptions on;  // defaults: 0.2 deg at 11, 17, 27 Hz
  SimImuOptions off = on;
  off.vibration_deg = 0;
  std::string err;
  ASSERT_TRUE(on.Check(&err)) << err;
  // 4 s at 400 Hz: every tone (and 14 Hz) falls on a DFT bin.
  const auto a = SimulateImu(flight, on, 10, 14 - 1.0 / 400, 3);
  const auto b = SimulateImu(flight, off, 10, 14 - 1.0 / 400, 3);
  ASSERT_EQ(a.size(), 1600u);
  ASSERT_EQ(b.size(), a.size());
  // Same noise draws with and without: the difference is the vibration.
  const auto amplitude = [&](double f, int axis) {
    double c = 0, s = 0;
    for (size_t i = 0; i < a.size(); ++i) {
      const double d = a[i].gyro[axis] - b[i].gyro[axis];
      c += d * std::cos(2 * M_PI * f * a[i].t_s);
      s += d * std::sin(2 * M_PI * f * a[i].t_s);
    }
    return 2 * std::hypot(c, s) / a.size();
  };
  for (double f : on.vibration_hz) {
    const double rate = 2 * M_PI * f * on.vibration_deg * M_PI / 180;
    EXPECT_NEAR(amplitude(f, 0), rate, 0.01 * rate) << f;
    EXPECT_NEAR(amplitude(f, 1), rate, 0.01 * rate) << f;
    EXPECT_NEAR(amplitude(f, 2), on.vibration_yaw_fraction * rate, 0.01 * rate) << f;
  }
  EXPECT_LT(amplitude(14, 0), 1e-6);
  // The peak rate is what trips a per-sample 0.4 rad/s rule ...
  double peak = 0;
  for (const auto& s : a) peak = std::max(peak, s.gyro.norm());
  EXPECT_GT(peak, 0.4);
  // ... while the flight's true rotation is untouched and the accelerometer
  // sees gravity tilted by at most the vibration angle (3 tones x 0.2 deg).
  for (size_t i = 0; i < a.size(); i += 40) {
    EXPECT_LT((a[i].accel - b[i].accel).norm(), kSimGravity * 3 * 0.2 * M_PI / 180 * 1.5);
  }
  // Seeded: the same seed repeats, another one moves the phases.
  const auto a2 = SimulateImu(flight, on, 10, 11, 3);
  const auto a3 = SimulateImu(flight, on, 10, 11, 4);
  EXPECT_EQ(a2[100].gyro, a[100].gyro);
  EXPECT_GT((a3[100].gyro - a2[100].gyro).norm(), 1e-3);
  on.vibration_hz = {250};  // above Nyquist at 400 Hz
  EXPECT_FALSE(on.Check(&err));
}

TEST(SimImu, DefaultVibrationPassesTheRotationFilterAndTurnsDoNot) {
  const SimFlight flight(TestFlight(), 71);
  const auto sim = SimulateImu(flight, SimImuOptions(), 0, flight.duration_s(), 7);
  std::vector<ImuRateSample> imu(sim.size());
  for (size_t i = 0; i < sim.size(); ++i) {
    imu[i].t_s = sim[i].t_s;
    imu[i].omega_rad_s = sim[i].gyro;
  }
  const auto spans = RotationRejectSpans(RotationFilterOptions(), imu);
  RotationFilterOptions raw;
  raw.averaging_window_s = 0;
  const auto raw_spans = RotationRejectSpans(raw, imu);
  int line_samples = 0, line_rejected = 0, line_rejected_raw = 0, turn_rejected = 0;
  int turn_samples = 0;
  for (double t = 0; t < flight.duration_s(); t += 0.05) {
    const std::string label = flight.SegmentLabel(t);
    if (label.rfind("line", 0) == 0) {
      ++line_samples;
      line_rejected += InSpans(spans, t);
      line_rejected_raw += InSpans(raw_spans, t);
    }
    // The middle of a turn (at full yaw rate).
    if (label == "turn" && flight.AngularVelocityInCam0(t).norm() > 0.7) {
      ++turn_samples;
      turn_rejected += InSpans(spans, t);
    }
  }
  ASSERT_GT(line_samples, 100);
  ASSERT_GT(turn_samples, 5);
  // Away from the turns (a line's ends are within the guard), nothing goes.
  EXPECT_LT(line_rejected, line_samples / 10);
  EXPECT_GT(line_rejected_raw, line_samples / 2);  // the per-sample rule
  EXPECT_EQ(turn_rejected, turn_samples);
}

TEST(SimGnss, ErrorStatisticsMatchSigma) {
  SimFlightOptions fo = TestFlight();
  fo.num_lines = 1;
  fo.line_length_m = 20;
  const SimFlight flight(fo, 71);
  for (const char* name : {"consumer", "rtk", "0.5"}) {
    const SimGnssOptions o = GnssOptionsFromName(name);
    // Long record: the bias (tau 60 s) averages out over ~3 h.
    const auto g = SimulateGnss(flight, o, 0, 10000, 42);
    double s[3] = {0, 0, 0}, s2[3] = {0, 0, 0}, d2 = 0;
    for (size_t i = 0; i < g.size(); ++i) {
      const Eigen::Vector3d e = g[i].measured - g[i].truth;
      for (int k = 0; k < 3; ++k) {
        s[k] += e[k];
        s2[k] += e[k] * e[k];
      }
      if (i > 0) {
        const double de = (e.x() - (g[i - 1].measured - g[i - 1].truth).x());
        d2 += de * de;
      }
    }
    const double n = static_cast<double>(g.size());
    for (int k = 0; k < 3; ++k) {
      const double sigma = k < 2 ? o.sigma_h_m : o.sigma_v_m;
      const double std = std::sqrt(s2[k] / n - (s[k] / n) * (s[k] / n));
      EXPECT_NEAR(std, sigma, 0.15 * sigma) << name << " axis " << k;
    }
    // Successive differences see only the white part: sqrt(2) * 0.6 sigma.
    EXPECT_NEAR(std::sqrt(d2 / (n - 1)), std::sqrt(2.0) * 0.6 * o.sigma_h_m, 0.05 * o.sigma_h_m)
        << name;
  }
  EXPECT_THROW(GnssOptionsFromName("bogus"), Error);
}

TEST(SimRange, MeasuresHeightWithLatency) {
  const SimFlight flight(TestFlight(), 71);
  SimWorldOptions wo;
  const SimWorld world(wo);
  SimRangeOptions o;
  o.noise_m = 0;
  o.latency_s = 0.05;
  const auto r = SimulateRange(flight, world, o, 0, flight.duration_s(), 1);
  ASSERT_GT(r.size(), 100u);
  for (size_t i = 0; i < r.size(); i += 7) {
    // Nadir camera: range = height / cos(tilt) at the measurement time.
    const Rigid3d p = flight.WorldFromCam0(std::max(0.0, r[i].t_s - o.latency_s));
    const double cos_tilt = -(p.rotation * Eigen::Vector3d::UnitZ()).z();
    EXPECT_NEAR(r[i].range_m, p.translation.z() / cos_tilt, 1e-6);
  }
}

TEST(SimSync, PatternRecoveredAndClocksFitByTheSyncStage) {
  std::vector<SimClock> clocks(3);
  clocks[0] = {"events", 0.0, 0.0, 1e-6, 0.0};
  clocks[1] = {"rgb", 1.734, 23.0, 2e-5, 0.01};
  clocks[2] = {"imu", -2.25, -31.0, 5e-5, 0.01};
  SimSyncOptions so;
  const auto recs = SimulateSync(so, clocks, 120, 5);
  ASSERT_EQ(recs.size(), 3u);
  SyncOptions opt;
  std::map<std::string, std::vector<double>> pulses;
  std::map<std::string, std::string> sources;
  for (const SimSyncRecord& r : recs) {
    EXPECT_LE(static_cast<int64_t>(r.local_t_s.size()), r.emitted);
    // The slot of every recorded pulse is recovered from the gap pattern.
    const PulseSlots slots = AssignPulseSlots(r.local_t_s, opt, r.clock.sensor);
    ASSERT_EQ(slots.slot.size(), r.slots.size());
    for (size_t i = 0; i < r.slots.size(); ++i) ASSERT_EQ(slots.slot[i], r.slots[i]) << i;
    pulses[r.clock.sensor] = r.local_t_s;
    sources[r.clock.sensor] = r.clock.sensor;
  }
  // Lost pulses happened (the train is not perfect) but never in the pattern.
  EXPECT_LT(recs[1].slots.size(), static_cast<size_t>(recs[1].emitted));
  const auto models = SynchroniseClocks(pulses, sources, opt);
  for (const ClockModel& m : models) {
    for (const SimClock& c : clocks) {
      if (c.sensor != m.sensor) continue;
      // events clock = truth: t = (local - offset) / (1 + drift).
      const double k = 1 + c.drift_ppm * 1e-6;
      EXPECT_NEAR(m.drift_ppm, (1 / k - 1) * 1e6, 0.5) << m.sensor;
      EXPECT_NEAR(m.offset_s, -c.offset_s / k, 2e-5) << m.sensor;
    }
  }
}

}  // namespace
}  // namespace evortho
