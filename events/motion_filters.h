// Frame selection for `evortho prepare` (issue 6, stages 1-3), following the
// EvMAPPER preprocessing (Cladera et al.): drop data while the platform turns
// (|omega| > 0.4 rad/s), drop data below 20 m above ground, then keep one
// frame every 2 m of GNSS track.
#pragma once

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
struct RotationFilterOptions {
  // Spans where the body rate norm exceeds this are dropped (rad/s).
  double max_rate_rad_s = 0.4;
  // Margin added before and after every span above the limit (s): motion blur
  // and IMU/camera latency make frames right next to a turn unreliable.
  double guard_s = 0.2;
  bool Check(std::string* error) const;
};

// Spans to drop. A sample above the limit covers the time up to its
// neighbouring samples, then the guard is added; overlapping spans merge.
// `imu` must be sorted by time.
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
  double agl_m = 0;        // the (lowest) height used for the decision
  bool from_range = false; // false: GNSS fallback (or no data at all)
  bool has_data = false;   // false: neither range nor GNSS covers t
};

class AltitudeFilter {
 public:
  // `range` and `track` must be sorted by time; either may be empty.
  AltitudeFilter(const AltitudeFilterOptions& options,
                 std::vector<RangeSample> range,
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
  static double Interp(const std::vector<double>& t,
                       const std::vector<double>& v, double t_s);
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

}  // namespace evortho
