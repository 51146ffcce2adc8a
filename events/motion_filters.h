// Frame selection for `evortho prepare` (issue 6, stages 1-3), following the
// EvMAPPER preprocessing (Cladera et al.): drop data while the platform turns
// (|omega| > 0.4 rad/s, here averaged over the frame's event window so that
// motor vibration does not count), drop data below 20 m above ground, then
// keep one frame every 2 m of GNSS track.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "io/sensor_samples.h"

namespace evortho {

// A GNSS fix in the local site frame (ENU metres).
struct TrackSample {
  double t_s = 0;
  Eigen::Vector3d enu_m = Eigen::Vector3d::Zero();
};

// Closed time interval [t0_s, t1_s].
struct TimeSpan {
  double t0_s = 0;
  double t1_s = 0;
};

// True when t_s lies in one of the sorted, disjoint spans.
bool InSpans(const std::vector<TimeSpan>& spans, double t_s);
// Sorts and merges overlapping spans.
std::vector<TimeSpan> MergeSpans(std::vector<TimeSpan> spans);

// --- 1. Rotation filter -----------------------------------------------------
// What blurs or smears a frame is the net rotation over the time it
// integrates (RGB exposure 5-15 ms; the event reconstruction reads
// ReconstructionOptions::history_s = 250 ms before each frame), not one
// 400 Hz gyro sample. The filter therefore judges
//   rate(t) = | (1/W) * integral_{t-W/2}^{t+W/2} omega(tau) dtau |,
// the norm of the centred moving average (boxcar) of the omega VECTOR, i.e.
// the net rotation over W divided by W. Per axis its frequency response is
//   |H(f)| = |sin(pi f W) / (pi f W)|   (zeros at f = k / W),
// so zero-mean motor vibration cancels while a turn does not: a vibration of
// amplitude A (rad) at any frequency contributes at most 2 A / W, whereas a
// turn at rate w lasting longer than W keeps its full rate w.
// With W = 0.25 s: 0.2 deg of vibration -> <= 0.028 rad/s per tone and axis
// (three such tones on three axes in phase <= 0.145 rad/s, 2.8x below
// 0.4 rad/s); a 0.75 rad/s turn of >= 1 s still reads 0.75 rad/s for all but
// W * (1/2 - 0.4/0.75) ~ 8 ms at each of its ends.
struct RotationFilterOptions {
  // Spans where the averaged body rate norm exceeds this are dropped (rad/s).
  double max_rate_rad_s = 0.4;
  // Width W of the centred moving average of omega (s); 0 = judge every raw
  // sample (the EvMAPPER rule, which rejects straight lines under ordinary
  // motor vibration). The default is the event reconstruction's history
  // (ReconstructionOptions::history_s): a caller reconstructing with another
  // history should pass that. Must be >= 0 and <= 10 s.
  double averaging_window_s = 0.25;
  // Margin added before and after every span above the limit (s): motion blur
  // and IMU/camera latency make frames right next to a turn unreliable.
  double guard_s = 0.2;
  bool Check(std::string* error) const;
};

// |mean omega| over [t0_s, t1_s] (rad/s): the net rotation over the span
// divided by its length, from the trapezoid integral of the samples (the
// span is clipped to the samples; a single instant or one sample gives the
// interpolated rate there). For a caller that knows a frame's event span.
// `imu` must be sorted by time; 0 when empty.
double NetRotationRate(const std::vector<ImuRateSample>& imu, double t0_s, double t1_s);

// The rate the filter judges at each IMU sample, next to the raw norm, for
// diagnostics (same order and size as `imu`). Near the ends of the record the
// window slides inside it instead of shrinking.
struct RotationRates {
  std::vector<double> raw_rad_s;       // |omega| of the sample
  std::vector<double> filtered_rad_s;  // |moving average of omega| over W
};
RotationRates ComputeRotationRates(const RotationFilterOptions& options,
                                   const std::vector<ImuRateSample>& imu);

// Spans to drop. A sample whose filtered rate is above the limit covers the
// time up to its neighbouring samples, then the guard is added; overlapping
// spans merge. `imu` must be sorted by time.
std::vector<TimeSpan> RotationRejectSpans(const RotationFilterOptions& options,
                                          const std::vector<ImuRateSample>& imu);

// --- 2. Altitude filter -----------------------------------------------------
struct AltitudeFilterOptions {
  // Frames below this height above ground are dropped (m).
  double min_agl_m = 20.0;
  // The range finder is not hardware-synced: its readings may lag or lead by
  // up to this much (s). A frame is kept only if every valid reading within
  // +-latency is above the limit, so latency cannot let a low frame through.
  double range_latency_s = 0.1;
  // Without a valid range reading within this distance in time (s), fall back
  // to the GNSS altitude above the take-off point.
  double max_range_gap_s = 0.5;
  // Range readings above this are treated as "no return" (m).
  double max_valid_range_m = 500.0;
  // Take-off altitude = median GNSS altitude of the first samples within this
  // many seconds of the first fix (s).
  double takeoff_window_s = 2.0;
  bool Check(std::string* error) const;
};

struct AltitudeDecision {
  bool keep = false;
  double agl_m = 0;         // the (lowest) height used for the decision
  bool from_range = false;  // false: GNSS fallback (or no data at all)
  bool has_data = false;    // false: neither range nor GNSS covers t
};

class AltitudeFilter {
 public:
  // `range` and `track` must be sorted by time; either may be empty.
  AltitudeFilter(const AltitudeFilterOptions& options, std::vector<RangeSample> range,
                 std::vector<TrackSample> track);
  AltitudeDecision At(double t_s) const;
  double takeoff_up_m() const { return takeoff_up_m_; }

 private:
  AltitudeFilterOptions options_;
  std::vector<RangeSample> range_;  // valid readings only
  std::vector<TrackSample> track_;
  double takeoff_up_m_ = 0;
};

// --- 3. Spatial downsampling ------------------------------------------------
// A GNSS track with moving-average smoothing (so that receiver noise does not
// inflate the travelled distance), linear interpolation and arc length.
class TrackInterpolator {
 public:
  // `smoothing_s`: width of the centred moving-average window (s, 0 = none).
  TrackInterpolator(std::vector<TrackSample> track, double smoothing_s,
                    bool horizontal_distance = true);
  bool Covers(double t_s) const;
  // Raw (unsmoothed) interpolated position, for per-frame geotags.
  Eigen::Vector3d PositionAt(double t_s) const;
  // Distance travelled along the smoothed track since its start (m).
  double ArcLengthAt(double t_s) const;
  size_t size() const { return raw_.size(); }

 private:
  static double Interp(const std::vector<double>& t, const std::vector<double>& v, double t_s);
  std::vector<double> t_;
  std::vector<TrackSample> raw_;
  std::vector<double> arc_m_;
};

struct DownsampleOptions {
  // Keep one frame every this many metres of GNSS track (m, > 0).
  double spacing_m = 2.0;
  // Moving-average window applied to GNSS before measuring distance (s).
  double gnss_smoothing_s = 1.0;
  // Measure horizontal distance only (altitude noise is larger).
  bool horizontal = true;
  bool Check(std::string* error) const;
};

// Indices into `candidate_times_s` (sorted, all covered by the track) that
// are kept: the first one, then each first candidate at least `spacing_m`
// further along the track than the last kept one. Since candidates are RGB
// frame times, every kept time has an RGB frame.
std::vector<size_t> SelectBySpacing(const DownsampleOptions& options,
                                    const TrackInterpolator& track,
                                    const std::vector<double>& candidate_times_s);

// --- Diagnostics ------------------------------------------------------------
// What the filters saw, for the message printed when they drop most frames.
struct FilterDropStats {
  int total_frames = 0;  // frames offered to the filters
  int kept_frames = 0;   // frames left after all of them
  // Dropped frames per reason, as in PrepareSummary::dropped ("rotation",
  // "altitude", "no_gnss", "no_events", "spacing", ...).
  std::map<std::string, int> dropped;
  std::vector<double> raw_rate_rad_s;       // RotationRates::raw_rad_s
  std::vector<double> filtered_rate_rad_s;  // RotationRates::filtered_rad_s
  std::vector<double> agl_m;                // AltitudeDecision::agl_m seen
};

enum class FilterDropVerdict {
  kFine,         // every filter kept at least half of the frames
  kMostDropped,  // some filter dropped more than half of the frames
  kAllDropped,   // nothing is left (the caller exits non-zero)
};
FilterDropVerdict JudgeFilterDrops(const FilterDropStats& stats);

// One paragraph: frames dropped per filter, |omega| percentiles 50/90/99 raw
// and filtered, AGL percentiles 5/50/95 against the limits, and the prepare
// flags that change the outcome (--max-rate, --rotation-window,
// --no-rotation-filter, --min-agl, --no-altitude-filter).
std::string FilterDropMessage(const FilterDropStats& stats, const RotationFilterOptions& rotation,
                              const AltitudeFilterOptions& altitude);

}  // namespace evortho
