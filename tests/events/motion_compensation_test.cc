#include "events/motion_compensation.h"

#include <cmath>

#include <gtest/gtest.h>

namespace evortho {
namespace {

std::vector<ImuRateSample> ConstantRate(const Eigen::Vector3d& w, double t0, double t1,
                                        double hz = 400) {
  std::vector<ImuRateSample> imu;
  for (double t = t0; t <= t1 + 1e-9; t += 1 / hz) imu.push_back({t, w});
  return imu;
}

TEST(GyroRotations, ConstantRateGivesTheExponential) {
  const Eigen::Vector3d w(0.3, -0.1, 0.2);
  const GyroRotations g(ConstantRate(w, 0, 2));
  EXPECT_TRUE(g.Covers(0.5, 1.5));
  EXPECT_FALSE(g.Covers(-0.1, 1.0));
  for (double t : {0.7, 1.0, 1.23, 1.6}) {
    const Eigen::Quaterniond expected(Eigen::AngleAxisd(w.norm() * (t - 1.0), w.normalized()));
    EXPECT_LT(g.RefFromT(1.0, t).angularDistance(expected), 1e-9) << t;
  }
}

TEST(GyroRotations, RatesAreRotatedIntoTheCamera) {
  // The IMU's x axis is the camera's y axis.
  const Eigen::Quaterniond cam_from_imu(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  const GyroRotations g(ConstantRate(Eigen::Vector3d(0.2, 0, 0), 0, 1), cam_from_imu);
  const Eigen::Quaterniond expected(Eigen::AngleAxisd(0.2 * 0.5, Eigen::Vector3d::UnitY()));
  EXPECT_LT(g.RefFromT(0.25, 0.75).angularDistance(expected), 1e-9);
}

Camera DistortedCamera() {
  Camera c;
  c.distortion = DistortionModel::kRadTan;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 250;
  c.cx = 160;
  c.cy = 120;
  c.coeffs = {-0.1, 0.02, 0.001, -0.0005};
  return c;
}

TEST(EventRotationWarper, EventsOfAFixedDirectionLandOnItsFrameTimePixel) {
  // A star (direction fixed in the world) seen by a camera turning at
  // 0.5 rad/s: over +-0.2 s its pixel sweeps ~25 px. Warped to t = 1 s every
  // event falls within half a pixel (plus rounding) of where the star is then.
  const Camera cam = DistortedCamera();
  const Eigen::Vector3d w(0.1, 0.5, 0.05);
  const GyroRotations gyro(ConstantRate(w, 0, 2));
  const Eigen::Vector3d d_ref = Eigen::Vector3d(0.15, -0.1, 1).normalized();  // direction at t_ref
  std::vector<Event> events;
  double swept_px = 0;
  const Eigen::Vector2d at_ref = cam.ImgFromCam(d_ref);
  for (int k = -200; k <= 200; ++k) {
    const double t = 1.0 + 0.001 * k;
    // Direction in the camera at t: inverse of ref_from_t.
    const Eigen::Vector3d d_t = gyro.RefFromT(1.0, t).conjugate() * d_ref;
    const Eigen::Vector2d px = cam.ImgFromCam(d_t);
    swept_px = std::max(swept_px, (px - at_ref).norm());
    Event e;
    e.t_us = static_cast<int64_t>(std::llround(t * 1e6));
    e.x = static_cast<uint16_t>(std::lround(px.x()));
    e.y = static_cast<uint16_t>(std::lround(px.y()));
    e.p = k % 2;
    events.push_back(e);
  }
  ASSERT_GT(swept_px, 20);
  const EventRotationWarper warper(cam);
  const RotationCompensationSummary s = warper.Warp(gyro, 1000000, &events);
  EXPECT_EQ(s.events, 401u);
  EXPECT_EQ(s.left_sensor, 0u);
  EXPECT_NEAR(s.max_angle_deg, w.norm() * 0.2 * 180 / M_PI, 0.05);
  ASSERT_EQ(events.size(), 401u);
  for (const Event& e : events) {
    EXPECT_LE(std::abs(e.x - at_ref.x()), 1.01);
    EXPECT_LE(std::abs(e.y - at_ref.y()), 1.01);
  }
}

TEST(EventRotationWarper, EventsTurnedOutOfTheSensorAreDropped) {
  const Camera cam = DistortedCamera();
  const GyroRotations gyro(ConstantRate(Eigen::Vector3d(0, 2.0, 0), 0, 2));
  // A pixel near the right edge 0.3 s after the reference: turned 0.6 rad
  // further right at the reference time, outside the sensor.
  std::vector<Event> events = {{1000000, 160, 120, 0}, {1300000, 310, 120, 1}};
  const RotationCompensationSummary s = EventRotationWarper(cam).Warp(gyro, 1000000, &events);
  EXPECT_EQ(s.left_sensor, 1u);
  ASSERT_EQ(events.size(), 1u);
  EXPECT_EQ(events[0].x, 160);
}

TEST(MotionClock, HalfSpeedDoublesTheRealSpan) {
  const MotionClock c([](double) { return 0.5; }, 10.0, 0.25, 0.25);
  EXPECT_NEAR(c.begin_s(), 9.5, 0.006);
  EXPECT_NEAR(c.end_s(), 10.5, 0.006);
  EXPECT_NEAR(c.TauAt(10.0), 10.0, 1e-12);
  EXPECT_NEAR(c.TauAt(9.6), 10.0 - 0.2, 1e-9);
  EXPECT_NEAR(c.TauAt(10.3), 10.15, 1e-9);
  std::vector<Event> ev = {{9800000, 0, 0, 1}, {10000000, 0, 0, 1}, {10400000, 0, 0, 0}};
  c.Apply(&ev);
  EXPECT_EQ(ev[0].t_us, 9900000);
  EXPECT_EQ(ev[1].t_us, 10000000);
  EXPECT_EQ(ev[2].t_us, 10200000);
}

TEST(MotionClock, VaryingRateIntegrates) {
  // rate = 1 before t_ref, 2 after: tau runs twice as fast after the frame.
  const MotionClock c([](double t) { return t < 5.0 ? 1.0 : 2.0; }, 5.0, 0.1, 0.5);
  EXPECT_NEAR(c.begin_s(), 4.9, 0.006);
  EXPECT_NEAR(c.end_s(), 5.25, 0.006);
  EXPECT_NEAR(c.TauAt(5.1), 5.2, 1e-9);
  EXPECT_NEAR(c.TauAt(4.95), 4.95, 1e-9);
}

}  // namespace
}  // namespace evortho
