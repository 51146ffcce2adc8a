// Simulated auxiliary sensors of the rig: IMU, GNSS, range finder and the
// sync-pulse recordings of every sensor on its own clock.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "sim/flight.h"
#include "sim/world.h"

namespace evortho {

struct SimImuOptions {
  double rate_hz = 400;
  // White noise densities: gyro rad/s/sqrt(Hz), accelerometer m/s^2/sqrt(Hz).
  double gyro_noise_density = 2e-4;
  double accel_noise_density = 2e-3;
  // Standard deviation of the constant turn-on biases.
  double gyro_bias_sigma = 2e-3;   // rad/s
  double accel_bias_sigma = 0.05;  // m/s^2
  // Vibration of the IMU mount at motor/propeller harmonics, which the
  // soft-mounted cameras do not share (SimFlightOptions::vibration_deg is
  // the small vibration they do share): the gyro reads it, the frames are not
  // blurred by it. Real rigs read 0.2 deg at 10-30 Hz, |omega| peaks of
  // 0.2-0.66 rad/s per tone, above the 0.4 rad/s rotation limit; prepare's
  // averaged rotation filter must pass it. Per tone an angle
  // A sin(2 pi f t + phase) about roll and pitch and yaw_fraction * A about
  // yaw, random phases from the seed; the accelerometer sees gravity
  // rotated by the same small angles.
  double vibration_deg = 0.2;                             // A per tone, 0 = off
  std::vector<double> vibration_hz = {11.0, 17.0, 27.0};  // tone frequencies
  double vibration_yaw_fraction = 0.3;                    // yaw amplitude / A
  bool Check(std::string* error) const;
};

struct SimImuSample {
  double t_s = 0;
  Eigen::Vector3d gyro = Eigen::Vector3d::Zero();   // rad/s, cam0 frame
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();  // specific force m/s^2, cam0
};

// Standard gravity used for the specific force (world z up).
inline constexpr double kSimGravity = 9.80665;

// Samples the IMU (rigidly in the cam0 frame) from t0 to t1.
std::vector<SimImuSample> SimulateImu(const SimFlight& flight, const SimImuOptions& options,
                                      double t0_s, double t1_s, uint64_t seed);

struct SimGnssOptions {
  double rate_hz = 5;
  // Horizontal 1-sigma error per axis (m) and vertical (m). The error is a
  // white part plus a slowly varying first-order Gauss-Markov bias:
  // sigma_white = 0.6 sigma, sigma_bias = 0.8 sigma (0.36 + 0.64 = 1), so
  // the total is sigma.
  double sigma_h_m = 0.02;
  double sigma_v_m = 0.03;
  // Correlation time of the bias, seconds.
  double bias_tau_s = 60;
  bool Check(std::string* error) const;
};

// "rtk" (2 cm / 3 cm), "consumer" (1.5 m / 2.5 m) or a number (horizontal
// sigma in metres, vertical 1.5x). Throws evortho::Error otherwise.
SimGnssOptions GnssOptionsFromName(const std::string& name);

struct SimGnssSample {
  double t_s = 0;
  Eigen::Vector3d truth = Eigen::Vector3d::Zero();     // grid frame
  Eigen::Vector3d measured = Eigen::Vector3d::Zero();  // grid frame
};

// Antenna = cam0 centre (no lever arm).
std::vector<SimGnssSample> SimulateGnss(const SimFlight& flight, const SimGnssOptions& options,
                                        double t0_s, double t1_s, uint64_t seed);

struct SimRangeOptions {
  double rate_hz = 60;
  // The value written at time t was measured at t - latency_s.
  double latency_s = 0.02;
  double noise_m = 0.02;
  double max_range_m = 100;
  bool Check(std::string* error) const;
};

struct SimRangeSample {
  double t_s = 0;
  double range_m = 0;
};

// Distance along the cam0 optical axis to the surface (ground or roof).
std::vector<SimRangeSample> SimulateRange(const SimFlight& flight, const SimWorld& world,
                                          const SimRangeOptions& options, double t0_s, double t1_s,
                                          uint64_t seed);

// One sensor's clock: local = offset_s + (1 + drift_ppm * 1e-6) * t + jitter.
struct SimClock {
  std::string sensor;
  double offset_s = 0;
  double drift_ppm = 0;
  double jitter_s = 2e-5;
  double lost_probability = 0.002;
};

struct SimSyncOptions {
  double period_s = 0.02;        // 50 Hz train
  double start_s = 0.3;          // true time of the anchor pulse
  std::vector<int> gap_pattern;  // empty = kDefaultSyncGapPattern
  // Pulses in the first `protected_slots` slots (the pattern) are never lost.
  int protected_slots = 40;
  bool Check(std::string* error) const;
};

struct SimSyncRecord {
  SimClock clock;
  std::vector<int64_t> slots;     // slot number of each recorded pulse
  std::vector<double> true_t_s;   // true emission times
  std::vector<double> local_t_s;  // times recorded on the sensor clock
  int64_t emitted = 0;            // pulses the board emitted
};

// The sync board's pulses (slots per events/sync.h) up to t_end, recorded by
// every clock.
std::vector<SimSyncRecord> SimulateSync(const SimSyncOptions& options,
                                        const std::vector<SimClock>& clocks, double t_end_s,
                                        uint64_t seed);

}  // namespace evortho
