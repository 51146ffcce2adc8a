#include "events/motion_filters.h"

#include <cmath>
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
  std::string err;
  ASSERT_TRUE(o.Check(&err));
  const auto spans = RotationRejectSpans(o, imu);
  ASSERT_EQ(spans.size(), 1u);
  EXPECT_NEAR(spans[0].t0_s, 5.0 - 0.0025 - 0.2, 1e-9);
  EXPECT_NEAR(spans[0].t1_s, 6.0 + 0.0025 + 0.2, 1e-9);
  EXPECT_TRUE(InSpans(spans, 5.5));
  EXPECT_TRUE(InSpans(spans, 4.85));   // guard before
  EXPECT_TRUE(InSpans(spans, 6.15));   // guard after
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
