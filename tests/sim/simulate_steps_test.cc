// The named steps of Simulate against known truth: frame times, event
// windows, sensor clocks (sim/simulate_internal.h).
#include <gtest/gtest.h>

#include <cmath>

#include "sim/simulate_internal.h"

namespace evortho {
namespace {
using namespace sim_internal;

TEST(SimulateSteps, RgbFramesEveryPeriodFromHalfAPeriodWhileTheExposureFits) {
  SimulatorOptions o;
  o.rgb_rate_hz = 10;
  o.rgb.exposure_max_s = 0.015;
  const std::vector<double> t = RgbFrameTimes(o, 1.0);
  ASSERT_EQ(t.size(), 10u);
  for (size_t k = 0; k < t.size(); ++k) EXPECT_NEAR(t[k], 0.05 + 0.1 * k, 1e-12);
  // A frame whose exposure would run past the end is not taken.
  o.rgb.exposure_max_s = 0.2;
  EXPECT_EQ(RgbFrameTimes(o, 1.0).size(), 9u);
  EXPECT_TRUE(RgbFrameTimes(o, 0.01).empty());
}

TEST(SimulateSteps, EventWindowsAroundFramesMergeWhenTheyOverlap) {
  SimulatorOptions o;
  o.event_window_s = 0;
  auto w = EventWindows(o, {0.1, 0.2}, 3.0);
  ASSERT_EQ(w.size(), 1u);
  EXPECT_EQ(w[0], std::make_pair(0.0, 3.0));

  o.event_window_s = 0.04;
  o.event_window_every = 1;
  w = EventWindows(o, {0.01, 0.5, 0.53, 2.99}, 3.0);
  ASSERT_EQ(w.size(), 3u);
  EXPECT_NEAR(w[0].first, 0.0, 1e-12);  // clipped at the start
  EXPECT_NEAR(w[0].second, 0.03, 1e-12);
  EXPECT_NEAR(w[1].first, 0.48, 1e-12);  // 0.5 and 0.53 merged
  EXPECT_NEAR(w[1].second, 0.55, 1e-12);
  EXPECT_NEAR(w[2].first, 2.97, 1e-12);
  EXPECT_NEAR(w[2].second, 3.0, 1e-12);  // clipped at the end

  o.event_window_every = 2;  // frames 0 and 2 only
  w = EventWindows(o, {0.1, 0.2, 0.3, 0.4}, 3.0);
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NEAR(w[0].first, 0.08, 1e-12);
  EXPECT_NEAR(w[1].first, 0.28, 1e-12);
}

TEST(SimulateSteps, ClocksTheEventCameraIsTheReference) {
  SimulatorOptions o;
  o.seed = 5;
  const std::vector<SimClock> clocks = SimulateClocks(o);
  ASSERT_EQ(clocks.size(), 3u);
  EXPECT_EQ(clocks[0].sensor, "events");
  EXPECT_EQ(clocks[0].offset_s, 0.0);
  EXPECT_EQ(clocks[0].drift_ppm, 0.0);
  EXPECT_EQ(clocks[0].jitter_s, 1e-6);
  EXPECT_EQ(clocks[1].sensor, "rgb");
  EXPECT_EQ(clocks[1].jitter_s, 2e-5);
  EXPECT_EQ(clocks[2].sensor, "imu");
  EXPECT_EQ(clocks[2].jitter_s, 5e-5);
  for (int k = 1; k < 3; ++k) {
    EXPECT_LE(std::abs(clocks[k].offset_s), 3.0);
    EXPECT_LE(std::abs(clocks[k].drift_ppm), 40.0);
    EXPECT_NE(clocks[k].offset_s, 0.0);
  }
  // The seed decides them.
  const std::vector<SimClock> again = SimulateClocks(o);
  EXPECT_EQ(again[1].offset_s, clocks[1].offset_s);
  o.seed = 6;
  EXPECT_NE(SimulateClocks(o)[1].offset_s, clocks[1].offset_s);
}

TEST(SimulateSteps, FrameNamesAndSrgbGray) {
  EXPECT_EQ(FrameName(42), "000042.png");
  cv::Mat lum(1, 3, CV_32F);
  lum.at<float>(0, 0) = 0;
  lum.at<float>(0, 1) = 1;
  lum.at<float>(0, 2) = 0.5f;
  const cv::Mat g = LinearToSrgb8(lum);
  EXPECT_EQ(g.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(g.at<uint8_t>(0, 1), 255);
  EXPECT_EQ(g.at<uint8_t>(0, 2), 188);  // sRGB of linear 0.5
}

}  // namespace
}  // namespace evortho
