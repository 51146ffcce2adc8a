#include "events/motion_filters.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <random>

#include <gtest/gtest.h>

namespace evortho {
namespace {

TEST(RotationFilter, DropsTurnWithGuard) {
  // 400 Hz IMU, a turn at 0.8 rad/s between 5 s and 6 s, else 0.1 rad/s.
  std::vector<ImuRateSample> imu;
  for (int i = 0; i <= 4000; ++i) {
    const double t = i / 400.0;
    ImuRateSample s;
    s.t_s = t;
    s.omega_rad_s = Eigen::Vector3d(0.05, 0.05, (t >= 5.0 && t <= 6.0) ? 0.8 : 0.05);
    imu.push_back(s);
  }
  RotationFilterOptions o;
  o.guard_s = 0.2;
  // Raw samples (the EvMAPPER rule): the edges and the single-sample spike
  // below are exact only without averaging; the averaged filter has its own
  // tests further down.
  o.averaging_window_s = 0;
  std::string err;
  ASSERT_TRUE(o.Check(&err));
  const auto spans = RotationRejectSpans(o, imu);
  ASSERT_EQ(spans.size(), 1u);
  EXPECT_NEAR(spans[0].t0_s, 5.0 - 0.0025 - 0.2, 1e-9);
  EXPECT_NEAR(spans[0].t1_s, 6.0 + 0.0025 + 0.2, 1e-9);
  EXPECT_TRUE(InSpans(spans, 5.5));
  EXPECT_TRUE(InSpans(spans, 4.85));  // guard before
  EXPECT_TRUE(InSpans(spans, 6.15));  // guard after
  EXPECT_FALSE(InSpans(spans, 4.7));
  EXPECT_FALSE(InSpans(spans, 6.3));
  // Norm, not a single axis: 0.3 on two axes is 0.42 > 0.4.
  imu[100].omega_rad_s = Eigen::Vector3d(0.3, 0.3, 0);
  EXPECT_EQ(RotationRejectSpans(o, imu).size(), 2u);
}

TEST(RotationFilter, BadOptions) {
  RotationFilterOptions o;
  o.max_rate_rad_s = 0;
  std::string err;
  EXPECT_FALSE(o.Check(&err));
  EXPECT_FALSE(err.empty());
  o = RotationFilterOptions();
  EXPECT_TRUE(o.Check(&err));
  o.averaging_window_s = -0.1;
  EXPECT_FALSE(o.Check(&err));
  o.averaging_window_s = NAN;
  EXPECT_FALSE(o.Check(&err));
}

// --- Averaged rotation filter on realistic IMU traces ----------------------
constexpr double kDeg = M_PI / 180;

// 400 Hz gyro on a straight line: per tone, angle A sin(2 pi f t + phase) on
// roll and pitch (A = amplitude_deg) and on yaw (0.3 A, yaw vibrates less),
// random phases per tone and axis; white noise of `noise_density`
// (rad/s/sqrt(Hz)) and a constant bias; plus `yaw_rate(t)` on z.
std::vector<ImuRateSample> VibratingImu(const std::vector<double>& tones_hz, double amplitude_deg,
                                        double duration_s, uint32_t seed,
                                        const std::function<double(double)>& yaw_rate) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> phase(0, 2 * M_PI);
  std::normal_distribution<double> n01(0, 1);
  // A VN-100 is ~6e-5 rad/s/sqrt(Hz); 5x worse for margin.
  const double noise_density = 3e-4, rate_hz = 400;
  const double sigma = noise_density * std::sqrt(rate_hz);
  const Eigen::Vector3d bias(1e-3, -2e-3, 1.5e-3);
  const Eigen::Vector3d scale(1, 1, 0.3);
  std::vector<Eigen::Vector3d> phases;
  for (size_t k = 0; k < tones_hz.size(); ++k) {
    phases.emplace_back(phase(rng), phase(rng), phase(rng));
  }
  std::vector<ImuRateSample> imu;
  for (int i = 0; i <= static_cast<int>(duration_s * rate_hz); ++i) {
    ImuRateSample s;
    s.t_s = i / rate_hz;
    for (size_t k = 0; k < tones_hz.size(); ++k) {
      const double w = 2 * M_PI * tones_hz[k];
      for (int a = 0; a < 3; ++a) {
        // d/dt of A sin(w t + phase): the rate of a small-angle vibration.
        s.omega_rad_s[a] +=
            scale[a] * amplitude_deg * kDeg * w * std::cos(w * s.t_s + phases[k][a]);
      }
    }
    s.omega_rad_s += bias + sigma * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    s.omega_rad_s.z() += yaw_rate(s.t_s);
    imu.push_back(s);
  }
  return imu;
}

double MaxOf(const std::vector<double>& v) {
  return v.empty() ? 0 : *std::max_element(v.begin(), v.end());
}

const std::vector<std::vector<double>> kVibrationCases = {{10}, {17}, {30}, {10, 17, 30}};

TEST(RotationFilter, MotorVibrationOnAStraightLineIsNotRejected) {
  const auto straight = [](double) { return 0.0; };
  for (const auto& tones : kVibrationCases) {
    const auto imu = VibratingImu(tones, 0.2, 20, 11, straight);
    RotationFilterOptions o;  // defaults
    const RotationRates rates = ComputeRotationRates(o, imu);
    ASSERT_EQ(rates.filtered_rad_s.size(), imu.size());
    // Raw peaks reach 2 pi f A = 0.22 .. 0.66 rad/s per axis ...
    if (tones.back() >= 17) {
      EXPECT_GT(MaxOf(rates.raw_rad_s), o.max_rate_rad_s) << tones.back();
      RotationFilterOptions raw = o;
      raw.averaging_window_s = 0;
      EXPECT_FALSE(RotationRejectSpans(raw, imu).empty()) << "old rule rejects vibration";
    }
    // ... the averaged rate stays below half of the limit (bound 2 A / W per
    // tone and axis).
    std::printf("tones %zu (last %.0f Hz): max |omega| raw %.3f, averaged %.3f rad/s\n",
                tones.size(), tones.back(), MaxOf(rates.raw_rad_s), MaxOf(rates.filtered_rad_s));
    EXPECT_LT(MaxOf(rates.filtered_rad_s), 0.5 * o.max_rate_rad_s) << tones.size();
    EXPECT_TRUE(RotationRejectSpans(o, imu).empty()) << tones.size();
  }
  // Any single frequency in the 10-30 Hz band, with margin.
  for (double f = 10; f <= 30; f += 0.5) {
    const auto imu = VibratingImu({f}, 0.2, 4, 3, straight);
    EXPECT_LT(MaxOf(ComputeRotationRates(RotationFilterOptions(), imu).filtered_rad_s), 0.5 * 0.4)
        << f << " Hz";
  }
}

TEST(RotationFilter, TurnUnderVibrationIsRejectedWithGuard) {
  // 0.75 rad/s yaw turn from 8 s to 10 s (86 deg).
  const double t0 = 8, t1 = 10, rate = 0.75;
  const auto turn = [&](double t) { return (t >= t0 && t < t1) ? rate : 0.0; };
  RotationFilterOptions o;
  for (const auto& tones : kVibrationCases) {
    const auto imu = VibratingImu(tones, 0.2, 20, 5, turn);
    const auto spans = RotationRejectSpans(o, imu);
    ASSERT_EQ(spans.size(), 1u) << tones.size();
    std::printf("turn, tones %zu: rejected [%.3f, %.3f] s\n", tones.size(), spans[0].t0_s,
                spans[0].t1_s);
    // The centred average of a step of height w crosses the limit r at
    // W (r / w - 1/2) = +8 ms inside each edge; vibration adds at most
    // ~0.15 rad/s to the average whose slope at the edge is w / W =
    // 3 rad/s^2, moving the crossing by <= 0.05 s. Plus one sample.
    const double inset = o.averaging_window_s * (o.max_rate_rad_s / rate - 0.5);
    const double tol = 0.05 + 1 / 400.0;
    EXPECT_NEAR(spans[0].t0_s, t0 + inset - o.guard_s, tol) << tones.size();
    EXPECT_NEAR(spans[0].t1_s, t1 - inset + o.guard_s, tol) << tones.size();
    EXPECT_TRUE(InSpans(spans, 9.0));
    EXPECT_FALSE(InSpans(spans, t0 - o.guard_s - 0.1));
    EXPECT_FALSE(InSpans(spans, t1 + o.guard_s + 0.1));
  }
  // A 1 s turn is rejected too (the requirement's shortest turn).
  const auto short_turn = [&](double t) { return (t >= 8 && t < 9) ? rate : 0.0; };
  const auto spans = RotationRejectSpans(o, VibratingImu({10, 17, 30}, 0.2, 20, 5, short_turn));
  ASSERT_EQ(spans.size(), 1u);
  EXPECT_TRUE(InSpans(spans, 8.5));
}

TEST(RotationFilter, SlowTurnUnderVibrationIsKept) {
  // 0.3 rad/s for 5 s (86 deg, a gentle curve): below the limit.
  const auto slow = [](double t) { return (t >= 5 && t < 10) ? 0.3 : 0.0; };
  for (const auto& tones : kVibrationCases) {
    const auto imu = VibratingImu(tones, 0.2, 20, 9, slow);
    EXPECT_TRUE(RotationRejectSpans(RotationFilterOptions(), imu).empty()) << tones.size();
  }
}

TEST(RotationFilter, NetRotationRateIsRotationOverDuration) {
  std::vector<ImuRateSample> imu;
  for (int i = 0; i <= 400; ++i) {
    ImuRateSample s;
    s.t_s = i / 400.0;
    // 0.2 deg at 20 Hz on x, constant 0.5 rad/s on z.
    const double w = 2 * M_PI * 20;
    s.omega_rad_s = Eigen::Vector3d(0.2 * kDeg * w * std::cos(w * s.t_s), 0, 0.5);
    imu.push_back(s);
  }
  // Whole vibration periods cancel (trapezoid error ~1e-3 of the peak).
  EXPECT_NEAR(NetRotationRate(imu, 0.1, 0.6), 0.5, 1e-3);
  // Half a period from a zero crossing of the angle: net 0 on x.
  EXPECT_NEAR(NetRotationRate(imu, 0.0, 0.025), 0.5, 1e-3);
  // Half a period from trough to crest: the swing 2 A over 25 ms, plus z
  // (trapezoid error ~ (w h)^2 / 12 = 0.8 % of the swing rate).
  EXPECT_NEAR(NetRotationRate(imu, 0.1 - 0.0125, 0.1 + 0.0125),
              std::hypot(2 * 0.2 * kDeg / 0.025, 0.5), 3e-3);
  // Clipped to the samples; an instant gives the interpolated rate.
  EXPECT_NEAR(NetRotationRate(imu, 0.5, 0.5), imu[200].omega_rad_s.norm(), 1e-9);
  EXPECT_NEAR(NetRotationRate(imu, -5, 0.5), NetRotationRate(imu, 0, 0.5), 1e-12);
  EXPECT_EQ(NetRotationRate({}, 0, 1), 0);
}

TEST(FilterDiagnostics, VerdictAndMessageNameCountsPercentilesAndFlags) {
  FilterDropStats st;
  st.total_frames = 100;
  st.kept_frames = 30;
  st.dropped = {{"rotation", 60}, {"altitude", 10}};
  for (int i = 0; i < 100; ++i) {
    // Nearest rank round(q (n - 1)): p90 = element 89, p99 = 98, p95 = 94.
    st.raw_rate_rad_s.push_back(0.01 * i);
    st.filtered_rate_rad_s.push_back(0.005 * i);
    st.agl_m.push_back(i);
  }
  EXPECT_EQ(JudgeFilterDrops(st), FilterDropVerdict::kMostDropped);
  const std::string m = FilterDropMessage(st, RotationFilterOptions(), AltitudeFilterOptions());
  for (const char* want :
       {"30 of 100", "rotation 60", "altitude 10", "p50/p90/p99 = 0.50/0.89/0.98",
        "p5/p50/p95 = 5.00/50.00/94.00", "--max-rate", "--rotation-window", "--no-rotation-filter",
        "--min-agl", "--no-altitude-filter", "0.25 s"}) {
    EXPECT_NE(m.find(want), std::string::npos) << want << "\n" << m;
  }
  st.kept_frames = 0;
  EXPECT_EQ(JudgeFilterDrops(st), FilterDropVerdict::kAllDropped);
  FilterDropStats fine;
  fine.total_frames = 10;
  fine.kept_frames = 8;
  fine.dropped = {{"altitude", 2}};
  EXPECT_EQ(JudgeFilterDrops(fine), FilterDropVerdict::kFine);
  const std::string m2 = FilterDropMessage(fine, RotationFilterOptions(), AltitudeFilterOptions());
  EXPECT_NE(m2.find("none seen"), std::string::npos) << m2;
  EXPECT_EQ(m2.find("--max-rate"), std::string::npos) << m2;  // rotation dropped nothing
}

TEST(AltitudeFilter, RangeWithLatencyAndGnssFallback) {
  // Climb at 2 m/s from 0 to 40 m AGL over 20 s. The range finder reports
  // with 60 ms latency (reading at t is the height at t - 0.06) at 60 Hz,
  // and has a gap between 30 s and 40 s (GNSS fallback there).
  std::vector<RangeSample> range;
  for (int i = 0; i < 60 * 50; ++i) {
    const double t = i / 60.0;
    if (t > 30 && t < 40) continue;
    const double h = std::min(40.0, 2.0 * std::max(0.0, t - 0.06));
    range.push_back({t, h});
  }
  range.push_back({25.0, NAN});  // invalid readings are ignored
  std::sort(range.begin(), range.end(),
            [](const RangeSample& a, const RangeSample& b) { return a.t_s < b.t_s; });
  std::vector<TrackSample> track;
  for (int i = 0; i <= 250; ++i) {
    const double t = i / 5.0;
    TrackSample s;
    s.t_s = t;
    // Take-off point at 100 m (ellipsoid), same profile.
    s.enu_m = Eigen::Vector3d(t, 0, 100.0 + std::min(40.0, 2.0 * t));
    track.push_back(s);
  }
  AltitudeFilterOptions o;
  o.range_latency_s = 0.1;
  AltitudeFilter filter(o, range, track);
  EXPECT_NEAR(filter.takeoff_up_m(), 102.0, 1e-9);  // median of first 2 s
  // True height 20 m is reached at t = 10 s. Latency-tolerant: a frame at
  // 10.1 s sees readings from 10.0 to 10.2 s whose lowest lags; still >= 20?
  EXPECT_FALSE(filter.At(9.9).keep);
  EXPECT_TRUE(filter.At(10.3).keep);
  const AltitudeDecision d = filter.At(10.3);
  EXPECT_TRUE(d.from_range);
  EXPECT_NEAR(d.agl_m, 2.0 * (10.2 - 0.06 - 1.0 / 60.0), 0.1);
  // Range gap: fall back to GNSS above take-off (40 + 100 - 102 = 38 m).
  const AltitudeDecision g = filter.At(35.0);
  EXPECT_FALSE(g.from_range);
  EXPECT_TRUE(g.has_data);
  EXPECT_NEAR(g.agl_m, 38.0, 1e-9);
  EXPECT_TRUE(g.keep);
  // Outside both: no data.
  EXPECT_FALSE(filter.At(100.0).has_data);
  EXPECT_FALSE(filter.At(100.0).keep);
}

TEST(Downsample, SpacingAlongNoisyTrack) {
  // 5 m/s along x for 60 s, GNSS at 5 Hz with 0.3 m noise; RGB at 20 Hz.
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.3);
  std::vector<TrackSample> track;
  for (int i = 0; i <= 300; ++i) {
    TrackSample s;
    s.t_s = i / 5.0;
    s.enu_m = Eigen::Vector3d(5.0 * s.t_s + noise(rng), noise(rng), 40 + noise(rng));
    track.push_back(s);
  }
  DownsampleOptions o;
  o.spacing_m = 2.0;
  TrackInterpolator interp(track, o.gnss_smoothing_s);
  std::vector<double> frames;
  for (int i = 20; i <= 1180; ++i) frames.push_back(i / 20.0);
  const auto kept = SelectBySpacing(o, interp, frames);
  // 58 s at 5 m/s = 290 m -> ~145 frames; smoothing keeps noise from
  // inflating the distance (raw noise would add ~30 %).
  EXPECT_GT(kept.size(), 125u);
  EXPECT_LT(kept.size(), 150u);
  for (size_t i = 1; i < kept.size(); ++i) {
    const double true_dist = 5.0 * (frames[kept[i]] - frames[kept[i - 1]]);
    EXPECT_GE(true_dist, 1.5);
    EXPECT_LE(true_dist, 3.0);
  }
  // Exact case without noise: frames every 0.25 m, spacing 2 m -> every 8th.
  std::vector<TrackSample> clean;
  for (int i = 0; i <= 300; ++i) {
    TrackSample s;
    s.t_s = i / 5.0;
    s.enu_m = Eigen::Vector3d(5.0 * s.t_s, 0, 40);
    clean.push_back(s);
  }
  TrackInterpolator clean_interp(clean, 0.0);
  const auto k2 = SelectBySpacing(o, clean_interp, frames);
  for (size_t i = 0; i < k2.size(); ++i) EXPECT_EQ(k2[i], 8 * i);
  EXPECT_NEAR(clean_interp.PositionAt(10.1).x(), 50.5, 1e-9);
  EXPECT_TRUE(clean_interp.Covers(60.0));
  EXPECT_FALSE(clean_interp.Covers(60.1));
}

}  // namespace
}  // namespace evortho
