#include "events/reconstruction.h"

#include <cmath>

#include <gtest/gtest.h>

#include "core/error.h"

namespace evortho {
namespace {

constexpr double kTwoPi = 6.283185307179586;

Event Ev(int64_t t, int x, int y, int p) {
  Event e;
  e.t_us = t;
  e.x = x;
  e.y = y;
  e.p = p;
  return e;
}

TEST(Hpf, HandComputedDecay) {
  ReconstructionOptions o;
  o.method = "hpf";
  o.cutoff_hz = 1.0;
  o.contrast_threshold = 0.25;
  auto r = MakeReconstructor(o, 4, 3);
  std::vector<Event> ev = {Ev(0, 1, 2, 1), Ev(100000, 1, 2, 1), Ev(150000, 3, 0, 0)};
  r->AddEvents(ev.data(), ev.size());
  const cv::Mat out = r->Render(200000);
  const double a = kTwoPi * 1.0;
  const double expect = (0.25 * std::exp(-a * 0.1) + 0.25) * std::exp(-a * 0.1);
  EXPECT_NEAR(out.at<float>(2, 1), expect, 1e-5);
  EXPECT_NEAR(out.at<float>(0, 3), -0.25 * std::exp(-a * 0.05), 1e-5);
  EXPECT_EQ(out.at<float>(0, 0), 0.f);
  r->Reset();
  EXPECT_EQ(r->Render(200000).at<float>(2, 1), 0.f);
}

TEST(Hpf, ZeroCutoffIntegratesLogIntensity) {
  // A pixel whose log intensity rises by 1.0 then falls by 0.4 with C = 0.2
  // fires 5 ON then 2 OFF events: the estimate is exactly +0.6.
  ReconstructionOptions o;
  o.method = "hpf";
  o.cutoff_hz = 0.0;
  o.contrast_threshold = 0.2;
  auto r = MakeReconstructor(o, 2, 2);
  std::vector<Event> ev;
  for (int i = 0; i < 5; ++i) ev.push_back(Ev(1000 * i, 0, 1, 1));
  for (int i = 0; i < 2; ++i) ev.push_back(Ev(10000 + 1000 * i, 0, 1, 0));
  r->AddEvents(ev.data(), ev.size());
  EXPECT_NEAR(r->Render(20000).at<float>(1, 0), 0.6, 1e-6);
}

// Events of a 1-D texture log I(x) = texture(x - v t) sliding past a 64 x 1
// sensor at v px/s, sampled every 0.5 ms, one event per threshold crossing.
std::vector<Event> SlidingTextureEvents(double v_px_s, double c) {
  auto texture = [](double x) {
    return 0.6 * std::sin(0.21 * x) + 0.4 * std::sin(0.53 * x + 1.0) +
           0.3 * std::sin(1.1 * x + 2.0);
  };
  std::vector<Event> ev;
  std::vector<double> ref(64);
  for (int x = 0; x < 64; ++x) ref[x] = texture(x);
  for (int k = 1; k <= 2000; ++k) {
    const double t = k * 0.0005;
    for (int x = 0; x < 64; ++x) {
      const double l = texture(x - v_px_s * t);
      while (l - ref[x] >= c) {
        ref[x] += c;
        ev.push_back(Ev(std::llround(t * 1e6), x, 0, 1));
      }
      while (ref[x] - l >= c) {
        ref[x] -= c;
        ev.push_back(Ev(std::llround(t * 1e6), x, 0, 0));
      }
    }
  }
  return ev;
}

double Correlation(const cv::Mat& a, const cv::Mat& b) {
  cv::Scalar ma, sa, mb, sb;
  cv::meanStdDev(a, ma, sa);
  cv::meanStdDev(b, mb, sb);
  return cv::mean((a - ma[0]).mul(b - mb[0]))[0] / (sa[0] * sb[0]);
}

TEST(Hpf2, FrameDoesNotDependOnTheDirectionOfMotion) {
  // The same texture seen at t = 0.5 s sliding right and sliding left: the
  // two-sided filter gives the same frame, the one-sided one does not.
  const double v = 40, c = 0.05;
  auto run = [&](const std::string& method, double velocity) {
    ReconstructionOptions o;
    o.method = method;
    o.cutoff_hz = 2.0;
    o.contrast_threshold = c;
    auto r = MakeReconstructor(o, 64, 1);
    std::vector<Event> ev = SlidingTextureEvents(velocity, c);
    r->AddEvents(ev.data(), ev.size());
    return r->Render(500000);
  };
  // At 0.5 s pixel x shows texture(x - 20) sliding right, texture(x + 20)
  // sliding left: pixel x of the first is pixel x - 40 of the second.
  const cv::Mat hpf_r = run("hpf", v), hpf_l = run("hpf", -v);
  const cv::Mat two_r = run("hpf2", v), two_l = run("hpf2", -v);
  const cv::Rect right(40, 0, 24, 1), left(0, 0, 24, 1);
  const double c_one = Correlation(hpf_r(right), hpf_l(left));
  const double c_two = Correlation(two_r(right), two_l(left));
  EXPECT_GT(c_two, 0.95) << "one-sided " << c_one;
  EXPECT_LT(c_one, c_two - 0.15);
}

TEST(Hpf2, OnlyPastEventsAndOnlyFutureEventsAreMirrored) {
  // One ON event before t and one ON event after t (at the same distance):
  // forward +C e^{-a dt}, backward -C e^{-a dt}: the average is 0; two ON
  // events before t give C e^{-a dt1} + C e^{-a dt2}, halved.
  ReconstructionOptions o;
  o.method = "hpf2";
  o.cutoff_hz = 1.0;
  o.contrast_threshold = 0.2;
  auto r = MakeReconstructor(o, 2, 1);
  std::vector<Event> ev = {Ev(100000, 0, 0, 1), Ev(200000, 1, 0, 1), Ev(250000, 1, 0, 1),
                           Ev(300000, 0, 0, 1)};
  r->AddEvents(ev.data(), ev.size());
  const cv::Mat out = r->Render(200000);
  const double a = kTwoPi * 1.0;
  EXPECT_NEAR(out.at<float>(0, 0), 0.5 * (0.2 * std::exp(-a * 0.1) - 0.2 * std::exp(-a * 0.1)),
              1e-5);
  // Pixel 1: the event at t itself is in the past; the one 50 ms later is
  // undone by the backward pass.
  EXPECT_NEAR(out.at<float>(0, 1), 0.5 * (0.2 - 0.2 * std::exp(-a * 0.05)), 1e-5);
}

TEST(ComplementaryFilter, BlendsFramesAndEvents) {
  ReconstructionOptions o;
  o.method = "cf";
  o.cutoff_hz = 2.0;
  o.contrast_threshold = 0.1;
  auto r = MakeReconstructor(o, 2, 1);
  const double a = kTwoPi * 2.0;
  cv::Mat f1(1, 2, CV_32F, cv::Scalar(-1.0f));
  cv::Mat f2(1, 2, CV_32F, cv::Scalar(-0.5f));
  r->AddLogFrame(0, f1);
  // At the first frame the state starts at the frame.
  EXPECT_NEAR(r->Render(0).at<float>(0, 0), -1.0, 1e-6);
  // An event at 50 ms on pixel 1: state unchanged relative to L_F (=L) + C.
  std::vector<Event> ev = {Ev(50000, 1, 0, 1)};
  r->AddEvents(ev.data(), ev.size());
  r->AddLogFrame(100000, f2);
  // Pixel 0: L stays -1 at the new frame (no jump), then relaxes to -0.5.
  EXPECT_NEAR(r->Render(100000).at<float>(0, 0), -1.0, 1e-6);
  const double e = std::exp(-a * 0.05);
  EXPECT_NEAR(r->Render(150000).at<float>(0, 0), -0.5 + e * (-1.0 + 0.5), 1e-5);
  // Pixel 1: -1 + 0.1 at 50 ms, propagated to 100 ms towards f1 (= -1).
  const double l100 = -1.0 + std::exp(-a * 0.05) * 0.1;
  EXPECT_NEAR(r->Render(150000).at<float>(0, 1), -0.5 + e * (l100 + 0.5), 1e-5);
}

TEST(CountFilter, HandComputedSequence) {
  ReconstructionOptions o;
  o.method = "count";
  o.cutoff_events = 10.0;
  o.contrast_threshold = 1.0;
  o.quiet_s = 1.0;  // nothing counts as quiet
  auto r = MakeReconstructor(o, 3, 3);
  std::vector<Event> ev = {Ev(0, 1, 1, 1), Ev(10, 1, 1, 1), Ev(20, 1, 1, 0)};
  r->AddEvents(ev.data(), ev.size());
  const double lam = std::exp(-0.1);
  double pbar = 0, l = 0;
  for (int p : {1, 1, -1}) {
    pbar = lam * pbar + (1 - lam) * p;
    l = lam * l + (p - pbar);
  }
  EXPECT_NEAR(r->Render(30).at<float>(1, 1), l, 1e-5);
  // When the pixel has gone quiet it is replaced by its 3x3 Gaussian average
  // (weights 1/4 centre, neighbours zero).
  o.quiet_s = 0.0;
  auto q = MakeReconstructor(o, 3, 3);
  q->AddEvents(ev.data(), ev.size());
  EXPECT_NEAR(q->Render(1000).at<float>(1, 1), 0.25 * l, 1e-5);
  EXPECT_NEAR(q->Render(1000).at<float>(0, 1), 0.125 * l, 1e-5);
}

TEST(Reconstruction, BadMethodIsAnError) {
  ReconstructionOptions o;
  o.method = "magic";
  std::string err;
  EXPECT_FALSE(o.Check(&err));
  EXPECT_THROW(MakeReconstructor(o, 10, 10), Error);
  o.method = "onnx:/nonexistent/model.onnx";
  EXPECT_THROW(MakeReconstructor(o, 10, 10), Error);
}

TEST(NormalizeContrast, PercentileStretch) {
  cv::Mat ramp(1, 101, CV_32F);
  for (int i = 0; i <= 100; ++i) ramp.at<float>(0, i) = static_cast<float>(i);
  ramp.at<float>(0, 50) = 1e6f;  // an outlier must not compress the range
  const cv::Mat out = NormalizeContrast(ramp, 2.0, 98.0);
  // 2nd percentile = 2, 98th = 99 (the outlier shifted the top by one).
  EXPECT_EQ(out.at<uint8_t>(0, 0), 0);
  EXPECT_EQ(out.at<uint8_t>(0, 2), 0);
  EXPECT_EQ(out.at<uint8_t>(0, 99), 255);
  EXPECT_NEAR(out.at<uint8_t>(0, 51), (51 - 2) * 255.0 / 97.0, 1.0);
  EXPECT_EQ(out.at<uint8_t>(0, 50), 255);
}

TEST(VoxelGrid, BilinearAndNormalised) {
  // bins = 3 over [0, 1000]: an ON event at t=0 goes to bin 0; an OFF event
  // at t=750 (bin position 1.5) splits 0.5/0.5 into bins 1 and 2.
  std::vector<Event> ev = {Ev(0, 0, 0, 1), Ev(750, 1, 0, 0)};
  const cv::Mat v = VoxelGrid(ev.data(), ev.size(), 0, 1000, 3, 2, 1);
  ASSERT_EQ(v.dims, 4);
  const float* p = v.ptr<float>();
  // Raw non-zero cells {1, -0.5, -0.5}: mean 0, sd sqrt(0.5).
  const double sd = std::sqrt(0.5);
  EXPECT_NEAR(p[0], 1.0 / sd, 1e-5);   // bin 0, pixel 0
  EXPECT_NEAR(p[1], 0.0, 1e-7);        // bin 0, pixel 1
  EXPECT_NEAR(p[3], -0.5 / sd, 1e-5);  // bin 1, pixel 1
  EXPECT_NEAR(p[5], -0.5 / sd, 1e-5);  // bin 2, pixel 1
}

TEST(EventCount, CountsPerPixel) {
  std::vector<Event> ev = {Ev(0, 1, 0, 1), Ev(1, 1, 0, 0), Ev(2, 0, 1, 1)};
  const cv::Mat c = EventCountImage(ev, 2, 2);
  EXPECT_EQ(c.at<float>(0, 1), 2.f);
  EXPECT_EQ(c.at<float>(1, 0), 1.f);
  EXPECT_EQ(c.at<float>(0, 0), 0.f);
}

}  // namespace
}  // namespace evortho
