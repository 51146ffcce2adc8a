#include "events/motion_compensation.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace evortho {

namespace {

// Centred moving average of the rates over +-half_s, counted in samples of
// the median spacing (a time test would flip at samples that lie exactly on
// the window edge); the window is cut at the ends of the record.
std::vector<Eigen::Vector3d> SmoothedRates(const std::vector<ImuRateSample>& imu, double half_s) {
  if (imu.size() < 3) {
    std::vector<Eigen::Vector3d> out;
    for (const ImuRateSample& s : imu) out.push_back(s.omega_rad_s);
    return out;
  }
  std::vector<double> dt;
  for (size_t k = 1; k < imu.size(); ++k) dt.push_back(imu[k].t_s - imu[k - 1].t_s);
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  const double step = dt[dt.size() / 2];
  const ptrdiff_t n = step > 0 ? static_cast<ptrdiff_t>(std::llround(half_s / step)) : 0;
  std::vector<Eigen::Vector3d> prefix(imu.size() + 1, Eigen::Vector3d::Zero());
  for (size_t k = 0; k < imu.size(); ++k) prefix[k + 1] = prefix[k] + imu[k].omega_rad_s;
  std::vector<Eigen::Vector3d> out(imu.size());
  const ptrdiff_t size = static_cast<ptrdiff_t>(imu.size());
  for (ptrdiff_t k = 0; k < size; ++k) {
    const ptrdiff_t lo = std::max<ptrdiff_t>(0, k - n), hi = std::min<ptrdiff_t>(size - 1, k + n);
    out[k] = (prefix[hi + 1] - prefix[lo]) / static_cast<double>(hi + 1 - lo);
  }
  return out;
}

}  // namespace

GyroRotations::GyroRotations(const std::vector<ImuRateSample>& imu_in,
                             const Eigen::Quaterniond& cam_from_imu, double smoothing_s) {
  std::vector<ImuRateSample> imu = imu_in;
  if (smoothing_s > 0) {
    const std::vector<Eigen::Vector3d> w = SmoothedRates(imu_in, 0.5 * smoothing_s);
    for (size_t k = 0; k < imu.size(); ++k) imu[k].omega_rad_s = w[k];
  }
  t_s_.reserve(imu.size());
  world_from_cam_.reserve(imu.size());
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  for (size_t k = 0; k < imu.size(); ++k) {
    if (k > 0) {
      const double dt = imu[k].t_s - imu[k - 1].t_s;
      if (!(dt > 0)) continue;  // duplicate or unordered stamp: skip the sample
      const Eigen::Vector3d w =
          cam_from_imu * (0.5 * (imu[k].omega_rad_s + imu[k - 1].omega_rad_s));
      const double angle = w.norm() * dt;
      if (angle > 0)
        q = (q * Eigen::Quaterniond(Eigen::AngleAxisd(angle, w.normalized()))).normalized();
    }
    t_s_.push_back(imu[k].t_s);
    world_from_cam_.push_back(q);
  }
}

bool GyroRotations::Covers(double t0_s, double t1_s) const {
  return !t_s_.empty() && t_s_.front() <= t0_s && t1_s <= t_s_.back();
}

Eigen::Quaterniond GyroRotations::WorldFromCam(double t_s) const {
  EVORTHO_CHECK(!t_s_.empty());
  if (t_s <= t_s_.front()) return world_from_cam_.front();
  if (t_s >= t_s_.back()) return world_from_cam_.back();
  const size_t k =
      static_cast<size_t>(std::upper_bound(t_s_.begin(), t_s_.end(), t_s) - t_s_.begin());
  const double w = (t_s - t_s_[k - 1]) / (t_s_[k] - t_s_[k - 1]);
  return world_from_cam_[k - 1].slerp(w, world_from_cam_[k]);
}

Eigen::Quaterniond GyroRotations::RefFromT(double t_ref_s, double t_s) const {
  return WorldFromCam(t_ref_s).conjugate() * WorldFromCam(t_s);
}

EventRotationWarper::EventRotationWarper(const Camera& camera) : camera_(camera) {
  rays_.resize(static_cast<size_t>(camera.width) * camera.height);
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x)
      rays_[static_cast<size_t>(y) * camera.width + x] =
          camera.CamFromImg(Eigen::Vector2d(x, y)).cast<float>();
}

RotationCompensationSummary EventRotationWarper::Warp(const GyroRotations& gyro, int64_t t_ref_us,
                                                      std::vector<Event>* events,
                                                      int64_t bin_us) const {
  RotationCompensationSummary s;
  s.events = events->size();
  const int w = camera_.width, h = camera_.height;
  size_t out = 0;
  size_t i = 0;
  while (i < events->size()) {
    // One rotation per time bin (0.5 ms: 0.04 px at 0.3 rad/s, f = 256 px).
    const int64_t bin_start = (*events)[i].t_us;
    size_t j = i;
    while (j < events->size() && (*events)[j].t_us < bin_start + bin_us) ++j;
    const double t_mid_s = 1e-6 * (0.5 * (bin_start + (*events)[j - 1].t_us));
    const Eigen::Quaterniond r = gyro.RefFromT(1e-6 * t_ref_us, t_mid_s);
    s.max_angle_deg =
        std::max(s.max_angle_deg, 2 * std::acos(std::min(1.0, std::abs(r.w()))) * 180 / M_PI);
    const Eigen::Matrix3f m = r.toRotationMatrix().cast<float>();
    for (size_t k = i; k < j; ++k) {
      Event e = (*events)[k];
      const Eigen::Vector3f ray = m * rays_[static_cast<size_t>(e.y) * w + e.x];
      if (!(ray.z() > 0)) {
        ++s.left_sensor;
        continue;
      }
      const Eigen::Vector2d px = camera_.ImgFromCam(ray.cast<double>());
      const long x = std::lround(px.x()), y = std::lround(px.y());
      if (!std::isfinite(px.x()) || !std::isfinite(px.y()) || x < 0 || y < 0 || x >= w || y >= h) {
        ++s.left_sensor;
        continue;
      }
      e.x = static_cast<uint16_t>(x);
      e.y = static_cast<uint16_t>(y);
      (*events)[out++] = e;
    }
    i = j;
  }
  events->resize(out);
  return s;
}

MotionClock::MotionClock(const std::function<double(double)>& rate, double t_ref_s,
                         double tau_before_s, double tau_after_s, double step_s) {
  EVORTHO_CHECK(step_s > 0 && tau_before_s >= 0 && tau_after_s >= 0);
  std::vector<double> back_t{t_ref_s}, back_tau{t_ref_s};
  // The rate is bounded away from 0 by the caller; 1e5 steps = 500 s cap.
  for (int k = 0; back_tau.back() > t_ref_s - tau_before_s && k < 100000; ++k) {
    const double t = back_t.back() - step_s;
    back_tau.push_back(back_tau.back() - step_s * rate(t + 0.5 * step_s));
    back_t.push_back(t);
  }
  t_s_.assign(back_t.rbegin(), back_t.rend());
  tau_s_.assign(back_tau.rbegin(), back_tau.rend());
  for (int k = 0; tau_s_.back() < t_ref_s + tau_after_s && k < 100000; ++k) {
    const double t = t_s_.back() + step_s;
    tau_s_.push_back(tau_s_.back() + step_s * rate(t - 0.5 * step_s));
    t_s_.push_back(t);
  }
}

double MotionClock::TauAt(double t_s) const {
  if (t_s <= t_s_.front()) return tau_s_.front() - (t_s_.front() - t_s);
  if (t_s >= t_s_.back()) return tau_s_.back() + (t_s - t_s_.back());
  const size_t k =
      static_cast<size_t>(std::upper_bound(t_s_.begin(), t_s_.end(), t_s) - t_s_.begin());
  const double w = (t_s - t_s_[k - 1]) / (t_s_[k] - t_s_[k - 1]);
  return tau_s_[k - 1] + w * (tau_s_[k] - tau_s_[k - 1]);
}

void MotionClock::Apply(std::vector<Event>* events) const {
  for (Event& e : *events) e.t_us = static_cast<int64_t>(std::llround(1e6 * TauAt(1e-6 * e.t_us)));
}

}  // namespace evortho
