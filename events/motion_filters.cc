#include "events/motion_filters.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <sstream>

#include "core/error.h"
#include "core/statistics.h"

namespace evortho {

bool InSpans(const std::vector<TimeSpan>& spans, double t_s) {
  auto it = std::upper_bound(spans.begin(), spans.end(), t_s,
                             [](double t, const TimeSpan& s) { return t < s.t0_s; });
  if (it == spans.begin()) return false;
  --it;
  return t_s <= it->t1_s;
}

std::vector<TimeSpan> MergeSpans(std::vector<TimeSpan> spans) {
  std::sort(spans.begin(), spans.end(),
            [](const TimeSpan& a, const TimeSpan& b) { return a.t0_s < b.t0_s; });
  std::vector<TimeSpan> merged;
  for (const TimeSpan& s : spans) {
    if (!merged.empty() && s.t0_s <= merged.back().t1_s) {
      merged.back().t1_s = std::max(merged.back().t1_s, s.t1_s);
    } else {
      merged.push_back(s);
    }
  }
  return merged;
}

bool RotationFilterOptions::Check(std::string* error) const {
  if (!(max_rate_rad_s > 0) || !std::isfinite(max_rate_rad_s)) {
    *error = "max_rate_rad_s must be > 0";
    return false;
  }
  if (!(averaging_window_s >= 0 && averaging_window_s <= 10)) {
    *error = "averaging_window_s must be in [0, 10] s";
    return false;
  }
  if (!(guard_s >= 0) || !std::isfinite(guard_s)) {
    *error = "guard_s must be >= 0";
    return false;
  }
  return true;
}

namespace {

// Trapezoid integral of omega from the first sample: integral_[k] is the
// integral up to imu[k].t_s, so any sub-span costs two lookups.
class RateIntegral {
 public:
  explicit RateIntegral(const std::vector<ImuRateSample>& imu) : imu_(imu) {
    integral_.resize(imu.size(), Eigen::Vector3d::Zero());
    for (size_t k = 1; k < imu.size(); ++k) {
      const double dt = imu[k].t_s - imu[k - 1].t_s;
      integral_[k] = integral_[k - 1] + 0.5 * dt * (imu[k - 1].omega_rad_s + imu[k].omega_rad_s);
    }
  }

  // Mean omega over [t0, t1] clipped to the samples.
  Eigen::Vector3d Mean(double t0, double t1) const {
    t0 = std::max(t0, imu_.front().t_s);
    t1 = std::min(t1, imu_.back().t_s);
    // Empty or inverted after clipping: the rate at the nearest instant.
    if (!(t1 - t0 > 1e-12)) return RateAt(std::min(t0, imu_.back().t_s));
    return (At(t1) - At(t0)) / (t1 - t0);
  }

 private:
  // Index k with t_k <= t < t_{k+1} (last segment for t = t_back).
  size_t Segment(double t) const {
    auto it = std::upper_bound(imu_.begin(), imu_.end(), t,
                               [](double v, const ImuRateSample& s) { return v < s.t_s; });
    size_t k = it == imu_.begin() ? 0 : static_cast<size_t>(it - imu_.begin()) - 1;
    return std::min(k, imu_.size() >= 2 ? imu_.size() - 2 : 0);
  }
  Eigen::Vector3d RateAt(double t) const {
    if (imu_.size() == 1) return imu_[0].omega_rad_s;
    const size_t k = Segment(t);
    const double span = imu_[k + 1].t_s - imu_[k].t_s;
    const double w = span > 0 ? (t - imu_[k].t_s) / span : 0;
    return (1 - w) * imu_[k].omega_rad_s + w * imu_[k + 1].omega_rad_s;
  }
  Eigen::Vector3d At(double t) const {
    if (imu_.size() == 1) return Eigen::Vector3d::Zero();
    const size_t k = Segment(t);
    const double dt = t - imu_[k].t_s;
    return integral_[k] + 0.5 * dt * (imu_[k].omega_rad_s + RateAt(t));
  }

  const std::vector<ImuRateSample>& imu_;
  std::vector<Eigen::Vector3d> integral_;
};

}  // namespace

double NetRotationRate(const std::vector<ImuRateSample>& imu, double t0_s, double t1_s) {
  if (imu.empty()) return 0;
  return RateIntegral(imu).Mean(t0_s, t1_s).norm();
}

RotationRates ComputeRotationRates(const RotationFilterOptions& options,
                                   const std::vector<ImuRateSample>& imu) {
  RotationRates rates;
  rates.raw_rad_s.reserve(imu.size());
  for (const ImuRateSample& s : imu) rates.raw_rad_s.push_back(s.omega_rad_s.norm());
  if (options.averaging_window_s <= 0 || imu.empty()) {
    rates.filtered_rad_s = rates.raw_rad_s;
    return rates;
  }
  const RateIntegral integral(imu);
  const double half = 0.5 * options.averaging_window_s;
  rates.filtered_rad_s.reserve(imu.size());
  const double front = imu.front().t_s, back = imu.back().t_s;
  for (const ImuRateSample& s : imu) {
    // At the ends of the record the window slides inside it rather than
    // shrinking, so the first and last frames get the same averaging.
    double t0 = s.t_s - half, t1 = s.t_s + half;
    if (t0 < front) t1 += front - t0, t0 = front;
    if (t1 > back) t0 -= t1 - back, t1 = back;
    rates.filtered_rad_s.push_back(integral.Mean(t0, t1).norm());
  }
  return rates;
}

std::vector<TimeSpan> RotationRejectSpans(const RotationFilterOptions& options,
                                          const std::vector<ImuRateSample>& imu) {
  const std::vector<double> rate = ComputeRotationRates(options, imu).filtered_rad_s;
  std::vector<TimeSpan> spans;
  for (size_t i = 0; i < imu.size(); ++i) {
    if (rate[i] <= options.max_rate_rad_s) continue;
    const double t_prev = i > 0 ? imu[i - 1].t_s : imu[i].t_s;
    const double t_next = i + 1 < imu.size() ? imu[i + 1].t_s : imu[i].t_s;
    spans.push_back({t_prev - options.guard_s, t_next + options.guard_s});
  }
  return MergeSpans(std::move(spans));
}

bool AltitudeFilterOptions::Check(std::string* error) const {
  if (!std::isfinite(min_agl_m)) {
    *error = "min_agl_m must be finite";
    return false;
  }
  if (!(range_latency_s >= 0) || !(max_range_gap_s > 0) || !(takeoff_window_s >= 0) ||
      !(max_valid_range_m > 0)) {
    *error =
        "range_latency_s, takeoff_window_s must be >= 0 and max_range_gap_s, "
        "max_valid_range_m > 0";
    return false;
  }
  return true;
}

AltitudeFilter::AltitudeFilter(const AltitudeFilterOptions& options, std::vector<RangeSample> range,
                               std::vector<TrackSample> track)
    : options_(options), track_(std::move(track)) {
  for (const RangeSample& r : range) {
    if (std::isfinite(r.range_m) && r.range_m > 0 && r.range_m <= options_.max_valid_range_m) {
      range_.push_back(r);
    }
  }
  if (!track_.empty()) {
    std::vector<double> ups;
    for (const TrackSample& s : track_) {
      if (s.t_s > track_.front().t_s + options_.takeoff_window_s) break;
      ups.push_back(s.enu_m.z());
    }
    std::nth_element(ups.begin(), ups.begin() + ups.size() / 2, ups.end());
    takeoff_up_m_ = ups[ups.size() / 2];
  }
}

AltitudeDecision AltitudeFilter::At(double t_s) const {
  AltitudeDecision d;
  // Range readings within +-latency: the lowest one decides.
  const double lat = options_.range_latency_s;
  auto lo = std::lower_bound(range_.begin(), range_.end(), t_s - lat,
                             [](const RangeSample& r, double t) { return r.t_s < t; });
  double lowest = INFINITY;
  for (auto it = lo; it != range_.end() && it->t_s <= t_s + lat; ++it) {
    lowest = std::min(lowest, it->range_m);
  }
  if (!std::isfinite(lowest)) {
    // No reading within the latency band: accept the nearest one if close.
    auto after = std::lower_bound(range_.begin(), range_.end(), t_s,
                                  [](const RangeSample& r, double t) { return r.t_s < t; });
    double best_dt = INFINITY;
    if (after != range_.end()) {
      best_dt = after->t_s - t_s;
      lowest = after->range_m;
    }
    if (after != range_.begin()) {
      auto before = std::prev(after);
      if (t_s - before->t_s < best_dt) {
        best_dt = t_s - before->t_s;
        lowest = before->range_m;
      }
    }
    if (!(best_dt <= options_.max_range_gap_s)) lowest = INFINITY;
  }
  if (std::isfinite(lowest)) {
    d.has_data = true;
    d.from_range = true;
    d.agl_m = lowest;
    d.keep = lowest >= options_.min_agl_m;
    return d;
  }
  // GNSS fallback: altitude above the take-off point.
  if (track_.size() >= 1 && t_s >= track_.front().t_s && t_s <= track_.back().t_s) {
    auto it = std::lower_bound(track_.begin(), track_.end(), t_s,
                               [](const TrackSample& s, double t) { return s.t_s < t; });
    double up;
    if (it == track_.begin()) {
      up = it->enu_m.z();
    } else {
      auto prev = std::prev(it);
      const double span = it->t_s - prev->t_s;
      const double w = span > 0 ? (t_s - prev->t_s) / span : 0;
      up = (1 - w) * prev->enu_m.z() + w * it->enu_m.z();
    }
    d.has_data = true;
    d.agl_m = up - takeoff_up_m_;
    d.keep = d.agl_m >= options_.min_agl_m;
  }
  return d;
}

TrackInterpolator::TrackInterpolator(std::vector<TrackSample> track, double smoothing_s,
                                     bool horizontal_distance)
    : raw_(std::move(track)) {
  const size_t n = raw_.size();
  t_.resize(n);
  for (size_t i = 0; i < n; ++i) t_[i] = raw_[i].t_s;
  // Centred moving average (two-pointer window).
  std::vector<Eigen::Vector3d> smooth(n);
  size_t lo = 0, hi = 0;
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  const double half = 0.5 * smoothing_s;
  for (size_t i = 0; i < n; ++i) {
    while (hi < n && t_[hi] <= t_[i] + half) sum += raw_[hi++].enu_m;
    while (t_[lo] < t_[i] - half) sum -= raw_[lo++].enu_m;
    smooth[i] = sum / static_cast<double>(hi - lo);
  }
  arc_m_.assign(n, 0.0);
  for (size_t i = 1; i < n; ++i) {
    Eigen::Vector3d d = smooth[i] - smooth[i - 1];
    if (horizontal_distance) d.z() = 0;
    arc_m_[i] = arc_m_[i - 1] + d.norm();
  }
}

bool TrackInterpolator::Covers(double t_s) const {
  return !t_.empty() && t_s >= t_.front() && t_s <= t_.back();
}

double TrackInterpolator::Interp(const std::vector<double>& t, const std::vector<double>& v,
                                 double t_s) {
  if (t.size() == 1) return v[0];
  auto it = std::lower_bound(t.begin(), t.end(), t_s);
  if (it == t.begin()) return v.front();
  if (it == t.end()) return v.back();
  const size_t i = it - t.begin();
  const double span = t[i] - t[i - 1];
  const double w = span > 0 ? (t_s - t[i - 1]) / span : 0;
  return (1 - w) * v[i - 1] + w * v[i];
}

Eigen::Vector3d TrackInterpolator::PositionAt(double t_s) const {
  EVORTHO_CHECK(!raw_.empty());
  auto it = std::lower_bound(t_.begin(), t_.end(), t_s);
  if (it == t_.begin()) return raw_.front().enu_m;
  if (it == t_.end()) return raw_.back().enu_m;
  const size_t i = it - t_.begin();
  const double span = t_[i] - t_[i - 1];
  const double w = span > 0 ? (t_s - t_[i - 1]) / span : 0;
  return (1 - w) * raw_[i - 1].enu_m + w * raw_[i].enu_m;
}

double TrackInterpolator::ArcLengthAt(double t_s) const {
  EVORTHO_CHECK(!raw_.empty());
  return Interp(t_, arc_m_, t_s);
}

bool DownsampleOptions::Check(std::string* error) const {
  if (!(spacing_m > 0) || !std::isfinite(spacing_m)) {
    *error = "spacing_m must be > 0";
    return false;
  }
  if (!(gnss_smoothing_s >= 0) || !std::isfinite(gnss_smoothing_s)) {
    *error = "gnss_smoothing_s must be >= 0";
    return false;
  }
  return true;
}

std::vector<size_t> SelectBySpacing(const DownsampleOptions& options,
                                    const TrackInterpolator& track,
                                    const std::vector<double>& candidate_times_s) {
  std::vector<size_t> kept;
  double last_arc = 0;
  for (size_t i = 0; i < candidate_times_s.size(); ++i) {
    const double arc = track.ArcLengthAt(candidate_times_s[i]);
    // Small tolerance so that exact multiples of the spacing are kept.
    if (kept.empty() || arc - last_arc >= options.spacing_m - 1e-9) {
      kept.push_back(i);
      last_arc = arc;
    }
  }
  return kept;
}

FilterDropVerdict JudgeFilterDrops(const FilterDropStats& stats) {
  if (stats.kept_frames <= 0) return FilterDropVerdict::kAllDropped;
  for (const auto& [reason, n] : stats.dropped) {
    if (2 * static_cast<int64_t>(n) > stats.total_frames) return FilterDropVerdict::kMostDropped;
  }
  return FilterDropVerdict::kFine;
}

namespace {

// "p50/p90/p99 = a/b/c unit" or "none seen".
std::string Percentiles(const std::vector<double>& v, const std::vector<double>& qs,
                        const char* unit) {
  if (v.empty()) return "none seen";
  std::ostringstream names, values;
  values << std::fixed << std::setprecision(2);
  for (size_t k = 0; k < qs.size(); ++k) {
    names << (k ? "/p" : "p") << static_cast<int>(std::lround(100 * qs[k]));
    values << (k ? "/" : "") << Quantile(v, qs[k]);
  }
  return names.str() + " = " + values.str() + " " + unit;
}

}  // namespace

std::string FilterDropMessage(const FilterDropStats& stats, const RotationFilterOptions& rotation,
                              const AltitudeFilterOptions& altitude) {
  std::ostringstream m;
  m << std::setprecision(3);
  m << stats.kept_frames << " of " << stats.total_frames << " frames survive the filters";
  if (!stats.dropped.empty()) {
    m << "; dropped:";
    bool first = true;
    for (const auto& [reason, n] : stats.dropped) {
      m << (first ? " " : ", ") << reason << " " << n;
      first = false;
    }
  }
  const auto count = [&](const char* reason) {
    auto it = stats.dropped.find(reason);
    return it == stats.dropped.end() ? 0 : it->second;
  };
  m << ". |omega| " << Percentiles(stats.raw_rate_rad_s, {0.5, 0.9, 0.99}, "rad/s") << " raw, "
    << Percentiles(stats.filtered_rate_rad_s, {0.5, 0.9, 0.99}, "rad/s") << " averaged over "
    << rotation.averaging_window_s << " s (limit " << rotation.max_rate_rad_s << " rad/s). AGL "
    << Percentiles(stats.agl_m, {0.05, 0.5, 0.95}, "m") << " (limit " << altitude.min_agl_m
    << " m).";
  // Point at the flags of the filters that did the dropping.
  std::vector<std::string> hints;
  if (count("rotation") > 0) {
    const double p90 = Quantile(stats.filtered_rate_rad_s, 0.9, 0);
    std::ostringstream h;
    h << std::setprecision(3);
    h << "raise --max-rate (now " << rotation.max_rate_rad_s;
    if (p90 > 0) h << ", averaged p90 " << p90;
    h << ") or lengthen --rotation-window (now " << rotation.averaging_window_s
      << " s; vibration averages out, turns do not), or pass --no-rotation-filter";
    hints.push_back(h.str());
  }
  if (count("altitude") > 0) {
    std::ostringstream h;
    h << std::setprecision(3);
    h << "lower --min-agl (now " << altitude.min_agl_m << " m";
    if (!stats.agl_m.empty()) h << ", median AGL " << Quantile(stats.agl_m, 0.5) << " m";
    h << ") or pass --no-altitude-filter";
    hints.push_back(h.str());
  }
  if (!hints.empty()) {
    m << " To keep more frames: ";
    for (size_t k = 0; k < hints.size(); ++k) m << (k ? "; " : "") << hints[k];
    m << ".";
  }
  return m.str();
}

}  // namespace evortho
