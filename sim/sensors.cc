#include "sim/sensors.h"

#include <cmath>
#include <cstdlib>
#include <random>

#include "core/error.h"
#include "events/sync.h"

namespace evortho {

bool SimImuOptions::Check(std::string* error) const {
  if (!(rate_hz > 1 && rate_hz <= 10000)) {
    *error = "IMU rate must be in (1, 10000] Hz";
    return false;
  }
  if (!(gyro_noise_density >= 0 && accel_noise_density >= 0 && gyro_bias_sigma >= 0 &&
        accel_bias_sigma >= 0)) {
    *error = "IMU noise parameters must be >= 0";
    return false;
  }
  if (!(vibration_deg >= 0 && vibration_deg < 5) ||
      !(vibration_yaw_fraction >= 0 && vibration_yaw_fraction <= 1)) {
    *error = "IMU vibration: amplitude in [0, 5) deg, yaw fraction in [0, 1]";
    return false;
  }
  for (double f : vibration_hz) {
    // Below Nyquist so that the sampled tone is the tone.
    if (!(f > 0 && f < 0.5 * rate_hz)) {
      *error = "IMU vibration frequencies must be in (0, rate_hz / 2)";
      return false;
    }
  }
  return true;
}

namespace {

// Small-angle mount vibration: angle vector theta(t) and its rate.
class MountVibration {
 public:
  MountVibration(const SimImuOptions& o, uint64_t seed) {
    if (o.vibration_deg <= 0) return;
    // Own stream: the noise draws of SimulateImu stay as without vibration.
    std::mt19937_64 rng(seed * 53 + 3);
    std::uniform_real_distribution<double> phase(0, 2 * M_PI);
    const double a = o.vibration_deg * M_PI / 180;
    for (double f : o.vibration_hz) {
      Tone t;
      t.w = 2 * M_PI * f;
      t.amplitude = Eigen::Vector3d(a, a, o.vibration_yaw_fraction * a);
      t.phase = Eigen::Vector3d(phase(rng), phase(rng), phase(rng));
      tones_.push_back(t);
    }
  }
  Eigen::Vector3d Angle(double t) const {
    Eigen::Vector3d theta = Eigen::Vector3d::Zero();
    for (const Tone& k : tones_) {
      for (int i = 0; i < 3; ++i) theta[i] += k.amplitude[i] * std::sin(k.w * t + k.phase[i]);
    }
    return theta;
  }
  Eigen::Vector3d Rate(double t) const {
    Eigen::Vector3d w = Eigen::Vector3d::Zero();
    for (const Tone& k : tones_) {
      for (int i = 0; i < 3; ++i) w[i] += k.amplitude[i] * k.w * std::cos(k.w * t + k.phase[i]);
    }
    return w;
  }

 private:
  struct Tone {
    double w = 0;
    Eigen::Vector3d amplitude = Eigen::Vector3d::Zero(), phase = Eigen::Vector3d::Zero();
  };
  std::vector<Tone> tones_;
};

}  // namespace

std::vector<SimImuSample> SimulateImu(const SimFlight& flight, const SimImuOptions& o, double t0,
                                      double t1, uint64_t seed) {
  std::mt19937_64 rng(seed * 31 + 1);
  std::normal_distribution<double> n01(0, 1);
  const Eigen::Vector3d bg(n01(rng), n01(rng), n01(rng));
  const Eigen::Vector3d ba(n01(rng), n01(rng), n01(rng));
  const double sg = o.gyro_noise_density * std::sqrt(o.rate_hz);
  const double sa = o.accel_noise_density * std::sqrt(o.rate_hz);
  std::vector<SimImuSample> out;
  const int64_t n = static_cast<int64_t>(std::floor((t1 - t0) * o.rate_hz)) + 1;
  out.reserve(n);
  const Eigen::Vector3d g_world(0, 0, -kSimGravity);
  const MountVibration vibration(o, seed);
  for (int64_t k = 0; k < n; ++k) {
    SimImuSample s;
    s.t_s = t0 + k / o.rate_hz;
    const Rigid3d world_from_cam0 = flight.WorldFromCam0(s.t_s);
    const Eigen::Vector3d w = flight.AngularVelocityInCam0(s.t_s);
    const Eigen::Vector3d a = flight.AccelerationInWorld(s.t_s);
    // Specific force: what an accelerometer at rest on the ground reads as
    // +g upwards.
    const Eigen::Vector3d f = world_from_cam0.rotation.conjugate() * (a - g_world);
    // Mount vibration: extra body rate, and the specific force seen in the
    // rotated mount (R^T f = f - theta x f for small theta).
    const Eigen::Vector3d f_mount = f - vibration.Angle(s.t_s).cross(f);
    s.gyro = w + vibration.Rate(s.t_s) + o.gyro_bias_sigma * bg +
             sg * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    s.accel =
        f_mount + o.accel_bias_sigma * ba + sa * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    out.push_back(s);
  }
  return out;
}

bool SimGnssOptions::Check(std::string* error) const {
  if (!(rate_hz > 0 && rate_hz <= 100)) {
    *error = "GNSS rate must be in (0, 100] Hz";
    return false;
  }
  if (!(sigma_h_m >= 0 && sigma_v_m >= 0 && sigma_h_m < 1000 && sigma_v_m < 1000)) {
    *error = "GNSS sigma must be in [0, 1000) m";
    return false;
  }
  if (!(bias_tau_s > 0)) {
    *error = "GNSS bias correlation time must be > 0";
    return false;
  }
  return true;
}

SimGnssOptions GnssOptionsFromName(const std::string& name) {
  SimGnssOptions o;
  if (name == "rtk") {
    o.sigma_h_m = 0.02;
    o.sigma_v_m = 0.03;
  } else if (name == "consumer") {
    o.sigma_h_m = 1.5;
    o.sigma_v_m = 2.5;
  } else {
    char* end = nullptr;
    const double s = std::strtod(name.c_str(), &end);
    if (name.empty() || end != name.c_str() + name.size() || !(s >= 0) || s > 1000) {
      throw Error("--gnss-noise must be rtk, consumer or a sigma in metres in [0, 1000], got '" +
                      name + "'",
                  "", "--gnss-noise");
    }
    o.sigma_h_m = s;
    o.sigma_v_m = 1.5 * s;
  }
  return o;
}

std::vector<SimGnssSample> SimulateGnss(const SimFlight& flight, const SimGnssOptions& o, double t0,
                                        double t1, uint64_t seed) {
  std::mt19937_64 rng(seed * 131 + 7);
  std::normal_distribution<double> n01(0, 1);
  const double dt = 1.0 / o.rate_hz;
  const double phi = std::exp(-dt / o.bias_tau_s);
  const double q = std::sqrt(1 - phi * phi);
  const Eigen::Vector3d sigma(o.sigma_h_m, o.sigma_h_m, o.sigma_v_m);
  // Stationary start of the Gauss-Markov bias.
  Eigen::Vector3d bias(n01(rng), n01(rng), n01(rng));
  std::vector<SimGnssSample> out;
  const int64_t n = static_cast<int64_t>(std::floor((t1 - t0) * o.rate_hz)) + 1;
  for (int64_t k = 0; k < n; ++k) {
    if (k > 0) bias = phi * bias + q * Eigen::Vector3d(n01(rng), n01(rng), n01(rng));
    SimGnssSample s;
    s.t_s = t0 + k * dt;
    s.truth = flight.WorldFromCam0(s.t_s).translation;
    const Eigen::Vector3d white(n01(rng), n01(rng), n01(rng));
    s.measured = s.truth + (0.6 * white + 0.8 * bias).cwiseProduct(sigma);
    out.push_back(s);
  }
  return out;
}

bool SimRangeOptions::Check(std::string* error) const {
  if (!(rate_hz > 0 && rate_hz <= 1000) || !(latency_s >= 0 && latency_s < 1) || !(noise_m >= 0) ||
      !(max_range_m > 1)) {
    *error = "range finder: rate (0, 1000] Hz, latency [0, 1) s, noise >= 0, max range > 1 m";
    return false;
  }
  return true;
}

std::vector<SimRangeSample> SimulateRange(const SimFlight& flight, const SimWorld& world,
                                          const SimRangeOptions& o, double t0, double t1,
                                          uint64_t seed) {
  std::mt19937_64 rng(seed * 17 + 5);
  std::normal_distribution<double> n01(0, 1);
  std::vector<SimRangeSample> out;
  const int64_t n = static_cast<int64_t>(std::floor((t1 - t0) * o.rate_hz)) + 1;
  for (int64_t k = 0; k < n; ++k) {
    SimRangeSample s;
    s.t_s = t0 + k / o.rate_hz;
    const Rigid3d pose = flight.WorldFromCam0(std::max(0.0, s.t_s - o.latency_s));
    const Eigen::Vector3d axis = pose.rotation * Eigen::Vector3d::UnitZ();
    Eigen::Vector3d hit;
    int surface;
    double r = o.max_range_m;
    if (world.Intersect(pose.translation, axis, &hit, &surface)) {
      r = std::min(o.max_range_m, (hit - pose.translation).norm() + o.noise_m * n01(rng));
    }
    s.range_m = std::max(0.0, r);
    out.push_back(s);
  }
  return out;
}

bool SimSyncOptions::Check(std::string* error) const {
  if (!(period_s > 1e-4 && period_s < 10) || !(start_s >= 0) || protected_slots < 0) {
    *error = "sync: period in (1e-4, 10) s, start >= 0, protected slots >= 0";
    return false;
  }
  for (int g : gap_pattern) {
    if (g < 1) {
      *error = "sync: gaps must be >= 1";
      return false;
    }
  }
  return true;
}

std::vector<SimSyncRecord> SimulateSync(const SimSyncOptions& o,
                                        const std::vector<SimClock>& clocks, double t_end,
                                        uint64_t seed) {
  const std::vector<int>& pattern = o.gap_pattern.empty() ? kDefaultSyncGapPattern : o.gap_pattern;
  int64_t pattern_len = 0;
  for (int g : pattern) pattern_len += g + 1;
  const int64_t total_slots =
      static_cast<int64_t>(std::floor((t_end - o.start_s) / o.period_s)) + 1;
  const int64_t num_regular = std::max<int64_t>(1, total_slots - pattern_len);
  const std::vector<int64_t> slots = SyncPulseSlots(pattern, num_regular);
  std::vector<SimSyncRecord> out;
  std::mt19937_64 rng(seed * 977 + 11);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> uni(0, 1);
  for (const SimClock& c : clocks) {
    SimSyncRecord rec;
    rec.clock = c;
    for (int64_t slot : slots) {
      const double t = o.start_s + slot * o.period_s;
      if (t > t_end) break;
      ++rec.emitted;
      if (slot >= o.protected_slots && uni(rng) < c.lost_probability) continue;
      rec.slots.push_back(slot);
      rec.true_t_s.push_back(t);
      rec.local_t_s.push_back(c.offset_s + (1 + c.drift_ppm * 1e-6) * t + c.jitter_s * n01(rng));
    }
    out.push_back(std::move(rec));
  }
  return out;
}

}  // namespace evortho
