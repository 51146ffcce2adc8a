#include "pipeline/prepare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <optional>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/geodesy.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "events/motion_compensation.h"
#include "events/remap.h"
#include "io/csv.h"
#include "io/event_reader.h"
#include "io/gnss.h"
#include "io/image_io.h"
#include "io/kalibr.h"
#include "pipeline/prepare_outputs.h"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace evortho {
namespace {

namespace fs = std::filesystem;

// Median of valid range readings within +-half_s of t; NaN if none.
double MedianRange(const std::vector<RangeSample>& range, double t_s, double half_s) {
  std::vector<double> v;
  auto it = std::lower_bound(range.begin(), range.end(), t_s - half_s,
                             [](const RangeSample& r, double t) { return r.t_s < t; });
  for (; it != range.end() && it->t_s <= t_s + half_s; ++it) {
    if (std::isfinite(it->range_m) && it->range_m > 0) v.push_back(it->range_m);
  }
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Median range near t_s and its sigma (PrepareOptions::range_*); NaN when
// no reading lies within the window.
struct RangeEstimate {
  double range_m = NAN;
  double sigma_m = NAN;
};
RangeEstimate EstimateRange(const std::vector<RangeSample>& range,
                            const std::vector<TrackSample>& track, double t_s,
                            const PrepareOptions& options) {
  RangeEstimate e;
  const double half_s = options.range_median_s;
  std::vector<double> v;
  auto it = std::lower_bound(range.begin(), range.end(), t_s - half_s,
                             [](const RangeSample& r, double t) { return r.t_s < t; });
  for (; it != range.end() && it->t_s <= t_s + half_s; ++it)
    if (std::isfinite(it->range_m) && it->range_m > 0) v.push_back(it->range_m);
  if (v.empty()) return e;
  e.range_m = Median(v, 0);
  std::vector<double> dev;
  for (double x : v) dev.push_back(std::abs(x - e.range_m));
  // 1.4826 MAD = sigma of a normal; the median's sigma is 1.25 sigma / sqrt(n).
  const double spread = v.size() >= 3
                            ? 1.2533 * 1.4826 * Median(dev, 0) / std::sqrt(double(v.size()))
                            : 0.1 * e.range_m;
  double v_up = 0;
  auto tk = std::lower_bound(track.begin(), track.end(), t_s,
                             [](const TrackSample& s, double t) { return s.t_s < t; });
  if (tk != track.end() && tk != track.begin()) {
    const auto a = std::prev(tk);
    if (tk->t_s > a->t_s) v_up = (tk->enu_m.z() - a->enu_m.z()) / (tk->t_s - a->t_s);
  }
  e.sigma_m = std::sqrt(spread * spread + std::pow(v_up * options.range_latency_allowance_s, 2) +
                        options.range_sigma_floor_m * options.range_sigma_floor_m);
  return e;
}

std::string FrameName(int i) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d.png", i);
  return buf;
}

cv::Mat ToFloat01(const cv::Mat& image8) {
  cv::Mat f;
  image8.convertTo(f, CV_32F, 1.0 / 255.0);
  return f;
}

cv::Mat ToByte(const cv::Mat& f01, const cv::Mat& valid) {
  cv::Mat b;
  f01.convertTo(b, CV_8U, 255.0);
  if (!valid.empty()) {
    cv::Mat black = cv::Mat::zeros(b.size(), b.type());
    black.copyTo(b, 255 - valid);
  }
  return b;
}

// Everything read from the recording, on its common clock.
struct PrepareInputs {
  std::string calib_source;
  std::vector<KalibrCamera> cams;
  Camera cam0, cam1, pinhole0;
  Rigid3d cam1_from_cam0;
  std::vector<RecordingFrame> frames;
  std::string gnss_source;
  std::vector<GnssSample> gnss;
  std::vector<TrackSample> track;  // site frame
  std::vector<ImuRateSample> imu;
  std::vector<RangeSample> range;
  std::unique_ptr<EventReader> reader;
  EventStreamInfo info;
};

// A kept frame and what it needs.
struct Job {
  int index = 0;     // output index
  size_t frame = 0;  // index into PrepareInputs::frames
  double t_s = 0;
  double range_m = 0;          // ground distance for the remap (range finder, else AGL)
  double range_sigma_m = NAN;  // finite only when range_m is a range finder reading
  bool no_events = false;      // set when its window held no event (stream gap)
};

}  // namespace

bool PrepareOptions::Check(std::string* error) const {
  if (!rotation.Check(error) || !altitude.Check(error) || !downsample.Check(error) ||
      !reconstruction.Check(error) || !fusion.Check(error) || !recording.Check(error)) {
    return false;
  }
  for (const std::string& m : fusion_methods) {
    const auto& names = FusionMethodNames();
    if (std::find(names.begin(), names.end(), m) == names.end()) {
      *error = UnknownFusionMethodMessage(m);
      return false;
    }
  }
  if (!(range_median_s >= 0) || max_frames < 0 || !(range_latency_allowance_s >= 0) ||
      !(range_sigma_floor_m > 0) ||
      !std::isfinite(range_latency_allowance_s + range_sigma_floor_m)) {
    *error =
        "range_median_s, range_latency_allowance_s and max_frames must be >= 0, "
        "range_sigma_floor_m > 0";
    return false;
  }
  if (!(gyro_smoothing_s >= 0)) {
    *error = "gyro_smoothing_s must be >= 0";
    return false;
  }
  if (!(min_time_rate > 0 && min_time_rate <= 1)) {
    *error = "min_time_rate must be in (0, 1]";
    return false;
  }
  return true;
}

std::string PrepareSummary::BriefReport() const {
  Str s;
  s << kept << " of " << rgb_frames << " frames kept (dropped:";
  for (const auto& [reason, n] : dropped) s << " " << reason << " " << n;
  s << "), " << events_read << " events read, " << total_seconds << " s for " << flight_duration_s
    << " s of flight";
  return s;
}

namespace {

// --- Inputs ------------------------------------------------------------------
PrepareInputs ReadInputs(const PrepareOptions& options, Recording& rec, PrepareSummary* summary) {
  PrepareInputs in;
  in.calib_source = rec.CalibrationSource();
  in.cams = rec.Cameras();
  if (in.cams.size() < 2)
    throw Error("needs cam0 (events) and cam1 (RGB)", in.calib_source, "cam1");
  if (!in.cams[1].cn_from_cnm1) {
    throw Error("cam1 needs T_cn_cnm1 (cam1_from_cam0)", in.calib_source, "cam1.T_cn_cnm1");
  }
  in.cam0 = in.cams[0].camera;
  in.cam1 = in.cams[1].camera;
  in.cam1_from_cam0 = *in.cams[1].cn_from_cnm1;
  in.pinhole0 = PinholeOf(in.cam0);

  in.frames = rec.RgbFrames();
  if (in.frames.empty()) throw Error("no RGB frames", rec.Describe().path);
  summary->rgb_frames = static_cast<int>(in.frames.size());
  summary->flight_duration_s = in.frames.back().t_s - in.frames.front().t_s;

  in.gnss_source = rec.GnssSource();
  in.gnss = rec.GnssTrack();
  if (in.gnss.empty()) throw Error("no GNSS fixes", in.gnss_source);
  const SiteFrame site(in.gnss.front().geodetic);
  for (const GnssSample& g : in.gnss) in.track.push_back({g.t_s, site.EnuFromGeodetic(g.geodetic)});

  if (!options.skip_rotation_filter || options.rotation_compensation) in.imu = rec.Imu();
  if (!options.skip_rotation_filter && in.imu.empty()) {
    throw Error(
        "no IMU samples (needed by the rotation filter; --no-rotation-filter to go without)",
        rec.Describe().path, "imu");
  }
  in.range = rec.Range();
  if (in.range.empty()) {
    LogWarning("prepare",
               "no range finder: altitude from GNSS above take-off, remap at that height");
  }
  in.reader = rec.OpenEvents();
  in.info = in.reader->Info();
  if (in.info.geometry.width != in.cam0.width || in.info.geometry.height != in.cam0.height) {
    throw Error(Str() << "event sensor is " << in.info.geometry.width << "x"
                      << in.info.geometry.height << " but the calibration's cam0 is "
                      << in.cam0.width << "x" << in.cam0.height,
                in.calib_source, "cam0.resolution");
  }
  return in;
}

// --- 1-3. Filters and downsampling --------------------------------------------
std::vector<Job> SelectFrames(const PrepareOptions& options, const PrepareInputs& in,
                              const std::string& source, PrepareSummary* summary,
                              std::vector<TimeSpan>* rotation_spans) {
  *rotation_spans = options.skip_rotation_filter ? std::vector<TimeSpan>{}
                                                 : RotationRejectSpans(options.rotation, in.imu);
  const AltitudeFilter altitude(options.altitude, in.range, in.track);
  const TrackInterpolator interp(in.track, options.downsample.gnss_smoothing_s,
                                 options.downsample.horizontal);
  const double w_s = options.reconstruction.window_s;
  std::vector<size_t> candidates;
  FilterDropStats stats;
  stats.total_frames = static_cast<int>(in.frames.size());
  for (size_t i = 0; i < in.frames.size(); ++i) {
    const double t = in.frames[i].t_s;
    if (!interp.Covers(t)) {
      ++summary->dropped["no_gnss"];
      continue;
    }
    const AltitudeDecision agl = altitude.At(t);
    if (std::isfinite(agl.agl_m)) stats.agl_m.push_back(agl.agl_m);
    if (t - w_s < in.info.t_first_us * 1e-6 || t > in.info.t_last_us * 1e-6) {
      ++summary->dropped["no_events"];
    } else if (InSpans(*rotation_spans, t)) {
      ++summary->dropped["rotation"];
    } else if (!options.skip_altitude_filter && !agl.keep) {
      ++summary->dropped["altitude"];
    } else {
      candidates.push_back(i);
    }
  }
  // A filter that drops most frames is usually a setting, not the flight:
  // say which, with the numbers behind it.
  stats.kept_frames = static_cast<int>(candidates.size());
  for (const char* r : {"no_gnss", "no_events", "rotation", "altitude"})
    stats.dropped[r] = summary->dropped[r];
  if (!options.skip_rotation_filter) {
    RotationRates rates = ComputeRotationRates(options.rotation, in.imu);
    stats.raw_rate_rad_s = std::move(rates.raw_rad_s);
    stats.filtered_rate_rad_s = std::move(rates.filtered_rad_s);
  }
  const FilterDropVerdict verdict = JudgeFilterDrops(stats);
  if (verdict == FilterDropVerdict::kAllDropped) {
    throw Error("no frame survives the filters: " +
                    FilterDropMessage(stats, options.rotation, options.altitude),
                source);
  }
  if (verdict == FilterDropVerdict::kMostDropped) {
    LogWarning("prepare", FilterDropMessage(stats, options.rotation, options.altitude));
  }
  std::vector<size_t> kept;
  if (options.skip_downsampling) {
    kept = candidates;
  } else {
    std::vector<double> times;
    for (size_t i : candidates) times.push_back(in.frames[i].t_s);
    for (size_t k : SelectBySpacing(options.downsample, interp, times))
      kept.push_back(candidates[k]);
    summary->dropped["spacing"] = static_cast<int>(candidates.size() - kept.size());
  }
  if (options.max_frames > 0 && static_cast<int>(kept.size()) > options.max_frames) {
    summary->dropped["max_frames"] = static_cast<int>(kept.size()) - options.max_frames;
    kept.resize(options.max_frames);
  }
  summary->kept = static_cast<int>(kept.size());
  LogInfo("prepare", Str() << "filters: " << kept.size() << " of " << in.frames.size()
                           << " frames kept (" << rotation_spans->size()
                           << " rotation spans, take-off altitude " << altitude.takeoff_up_m()
                           << " m in the site frame)");
  if (kept.empty()) throw Error("no frame survives the filters", source);
  std::vector<Job> jobs;
  for (size_t k = 0; k < kept.size(); ++k) {
    Job j;
    j.index = static_cast<int>(k);
    j.frame = kept[k];
    j.t_s = in.frames[kept[k]].t_s;
    const RangeEstimate re = EstimateRange(in.range, in.track, j.t_s, options);
    j.range_m = re.range_m;
    j.range_sigma_m = re.sigma_m;
    if (!std::isfinite(j.range_m)) j.range_m = altitude.At(j.t_s).agl_m;
    if (!(j.range_m > 0.5))
      throw Error(Str() << "no usable ground distance at t = " << j.t_s, source, "range");
    jobs.push_back(j);
  }
  return jobs;
}

// Speed-normalised filter time (MotionClock): horizontal speed over +-0.5 s of
// GNSS track, relative to the median of the kept frames.
class SpeedRate {
 public:
  SpeedRate(const PrepareOptions& options, const PrepareInputs& in, const std::vector<Job>& jobs)
      : interp_(in.track, options.downsample.gnss_smoothing_s, options.downsample.horizontal),
        min_rate_(options.min_time_rate) {
    const std::string& m = options.reconstruction.method;
    enabled_ = options.speed_normalised_time && (m == "hpf" || m == "hpf2");
    if (!enabled_) return;
    std::vector<double> speeds;
    for (const Job& j : jobs) speeds.push_back(SpeedAt(j.t_s));
    std::nth_element(speeds.begin(), speeds.begin() + speeds.size() / 2, speeds.end());
    reference_speed_ = speeds[speeds.size() / 2];
    LogInfo("prepare", Str() << "speed-normalised filter time: reference speed " << reference_speed_
                             << " m/s (median of the kept frames), rate clamped to [" << min_rate_
                             << ", " << 1 / min_rate_ << "]");
  }
  bool enabled() const { return enabled_; }
  double reference_speed() const { return reference_speed_; }
  double Rate(double t) const {
    if (!(reference_speed_ > 0)) return 1.0;
    return std::clamp(SpeedAt(t) / reference_speed_, min_rate_, 1 / min_rate_);
  }

 private:
  double SpeedAt(double t) const {
    double a = t - 0.5, b = t + 0.5;
    while (!interp_.Covers(a) && a < t) a += 0.05;
    while (!interp_.Covers(b) && b > t) b -= 0.05;
    if (!(b > a)) return 0.0;
    const Eigen::Vector3d d = interp_.PositionAt(b) - interp_.PositionAt(a);
    return std::hypot(d.x(), d.y()) / (b - a);
  }
  TrackInterpolator interp_;
  double min_rate_ = 0.25;
  bool enabled_ = false;
  double reference_speed_ = 0;
};

// Shared, read-only state of the per-frame steps.
struct FrameContext {
  const PrepareOptions& options;
  Recording& rec;
  PrepareInputs& in;
  const std::string& out_dir;
  const SpeedRate& speed;
  const GyroRotations* gyro = nullptr;
  const EventRotationWarper* warper = nullptr;
  cv::Mat undistort_map, undistort_valid;
  std::mutex reader_mutex;
};

// Per-thread accumulators (merged in a fixed order after the loop).
struct FrameTotals {
  double t_read = 0, t_recon = 0, t_remap = 0, t_fuse = 0, t_write = 0;
  int64_t events_read = 0, events_out_of_sensor = 0;
  int frames_compensated = 0;
  int64_t events_compensated_out = 0;
  std::vector<double> compensated_deg;
};

// The events a frame's reconstruction needs, rotation-compensated, with the
// time it renders at (speed-normalised when enabled). False: empty window.
bool ReadFrameEvents(FrameContext& ctx, const Job& job, std::vector<Event>* events,
                     std::vector<Event>* last, int64_t* t_render_us, int64_t* t_begin_out,
                     int64_t* t_end_out, FrameTotals* totals) {
  const ReconstructionOptions& ro = ctx.options.reconstruction;
  const int64_t span_us = static_cast<int64_t>(
      std::llround((ro.IsStateful() ? ro.history_s + ro.window_s : ro.window_s) * 1e6));
  const int64_t window_us = static_cast<int64_t>(std::llround(ro.window_s * 1e6));
  const int64_t t_end_us = static_cast<int64_t>(std::llround(job.t_s * 1e6)) + window_us / 2;
  int64_t t_begin_us = t_end_us - span_us;
  int64_t t_read_end_us = t_end_us + (ro.NeedsFuture() ? span_us - window_us : 0);
  std::optional<MotionClock> clock;
  if (ctx.speed.enabled()) {
    const SpeedRate& speed = ctx.speed;
    clock.emplace([&speed](double t) { return speed.Rate(t); }, 1e-6 * t_end_us,
                  1e-6 * (t_end_us - t_begin_us), 1e-6 * (t_read_end_us - t_end_us));
    t_begin_us = static_cast<int64_t>(std::floor(clock->begin_s() * 1e6));
    t_read_end_us = static_cast<int64_t>(std::ceil(clock->end_s() * 1e6));
  }
  events->clear();
  {
    std::lock_guard<std::mutex> lock(ctx.reader_mutex);
    ctx.in.reader->ReadWindow(t_begin_us, t_read_end_us, events);
  }
  // Events outside the sensor would corrupt the per-pixel state.
  const size_t n_before = events->size();
  const Camera& cam0 = ctx.in.cam0;
  events->erase(
      std::remove_if(events->begin(), events->end(),
                     [&](const Event& e) { return e.x >= cam0.width || e.y >= cam0.height; }),
      events->end());
  totals->events_read += static_cast<int64_t>(n_before);
  totals->events_out_of_sensor += static_cast<int64_t>(n_before - events->size());
  if (ctx.warper && ctx.gyro->Covers(1e-6 * t_begin_us, 1e-6 * t_read_end_us)) {
    const RotationCompensationSummary rc = ctx.warper->Warp(*ctx.gyro, t_end_us, events);
    ++totals->frames_compensated;
    totals->events_compensated_out += static_cast<int64_t>(rc.left_sensor);
    totals->compensated_deg.push_back(rc.max_angle_deg);
  }
  // Activity: events of the last window, per pixel (real time).
  last->clear();
  for (const Event& e : *events)
    if (e.t_us >= t_end_us - window_us && e.t_us <= t_end_us) last->push_back(e);
  // A stream gap (e.g. events recorded only around some frames): no event
  // frame can be made here; the frame is dropped, not faked.
  if (last->empty()) return false;
  *t_render_us = t_end_us;
  if (clock) {
    clock->Apply(events);
    *t_render_us = static_cast<int64_t>(std::llround(1e6 * clock->TauAt(1e-6 * t_end_us)));
  }
  *t_begin_out = t_begin_us;
  *t_end_out = t_end_us;
  return true;
}

// Log intensity of the frames inside [t_begin, t_end] fed between the events
// (complementary filter), then the remaining events.
void FeedEventsAndFrames(FrameContext& ctx, const Job& job, const std::vector<Event>& events,
                         int64_t t_begin_us, int64_t t_end_us, EventFrameReconstructor* recon) {
  if (!ctx.options.reconstruction.NeedsFrames()) {
    recon->AddEvents(events.data(), events.size());
    return;
  }
  size_t next = 0;
  for (size_t i = 0; i < ctx.in.frames.size(); ++i) {
    const int64_t tf = static_cast<int64_t>(std::llround(ctx.in.frames[i].t_s * 1e6));
    if (tf < t_begin_us || tf > t_end_us) continue;
    size_t upto = next;
    while (upto < events.size() && events[upto].t_us < tf) ++upto;
    recon->AddEvents(events.data() + next, upto - next);
    next = upto;
    double d = MedianRange(ctx.in.range, ctx.in.frames[i].t_s, ctx.options.range_median_s);
    if (!std::isfinite(d)) d = job.range_m;
    const cv::Mat gray = ToGray8(ctx.rec.ReadRgb(i));
    const cv::Mat in0 = ApplyRemap(
        ToFloat01(gray), GroundPlaneRemapMap(ctx.in.cam0, ctx.in.cam1, ctx.in.cam1_from_cam0, d));
    cv::Mat log_frame;
    cv::log(cv::max(in0, 1.0 / 255.0), log_frame);
    recon->AddLogFrame(tf, log_frame);
  }
  recon->AddEvents(events.data() + next, events.size() - next);
}

// RGB frame of the job remapped into the undistorted event camera (8-bit BGR).
cv::Mat RemapRgb(FrameContext& ctx, const Job& job, cv::Mat* rgb_valid) {
  const cv::Mat rgb_src = ctx.rec.ReadRgb(job.frame);
  cv::Mat rgb_bgr;
  if (rgb_src.channels() == 1)
    cv::cvtColor(rgb_src, rgb_bgr, cv::COLOR_GRAY2BGR);
  else if (rgb_src.channels() == 4)
    cv::cvtColor(rgb_src, rgb_bgr, cv::COLOR_BGRA2BGR);
  else
    rgb_bgr = rgb_src;
  if (rgb_bgr.depth() != CV_8U) rgb_bgr.convertTo(rgb_bgr, CV_8U, 1.0 / 257.0);
  const Camera& cam1 = ctx.in.cam1;
  if (rgb_bgr.cols != cam1.width || rgb_bgr.rows != cam1.height) {
    throw Error(Str() << "image is " << rgb_bgr.cols << "x" << rgb_bgr.rows
                      << ", the calibration's cam1 is " << cam1.width << "x" << cam1.height,
                ctx.in.frames[job.frame].name);
  }
  return ApplyRemap(rgb_bgr,
                    GroundPlaneRemapMap(ctx.in.pinhole0, cam1, ctx.in.cam1_from_cam0, job.range_m),
                    rgb_valid);
}

// Steps 4-6 for one frame; false when its event window was empty.
bool ProcessFrame(FrameContext& ctx, const Job& job,
                  std::unique_ptr<EventFrameReconstructor>* recon, FrameTotals* totals) {
  const PrepareOptions& options = ctx.options;
  const ReconstructionOptions& ro = options.reconstruction;
  const Camera& cam0 = ctx.in.cam0;
  Timer st;
  std::vector<Event> events, last;
  int64_t t_render_us = 0, t_begin_us = 0, t_end_us = 0;
  const bool have =
      ReadFrameEvents(ctx, job, &events, &last, &t_render_us, &t_begin_us, &t_end_us, totals);
  totals->t_read += st.ElapsedSeconds();
  if (!have) return false;

  st = Timer();
  if (!*recon) *recon = MakeReconstructor(ro, cam0.width, cam0.height);
  (*recon)->Reset();
  FeedEventsAndFrames(ctx, job, events, t_begin_us, t_end_us, recon->get());
  const cv::Mat raw = (*recon)->Render(t_render_us);
  const cv::Mat raw_pinhole = ApplyRemap(raw, ctx.undistort_map);
  const cv::Mat events8 =
      NormalizeContrast(raw_pinhole, ro.percentile_low, ro.percentile_high, ctx.undistort_valid);
  const cv::Mat activity =
      ApplyRemap(EventCountImage(last, cam0.width, cam0.height), ctx.undistort_map);
  totals->t_recon += st.ElapsedSeconds();

  st = Timer();
  cv::Mat rgb_valid;
  const cv::Mat rgb0 = RemapRgb(ctx, job, &rgb_valid);
  cv::Mat valid;
  cv::bitwise_and(rgb_valid, ctx.undistort_valid, valid);
  totals->t_remap += st.ElapsedSeconds();

  st = Timer();
  std::vector<cv::Mat> fused;
  if (!options.fusion_methods.empty()) {
    FusionInputs fin;
    fin.rgb = ToFloat01(rgb0);
    fin.pan = ToFloat01(events8);
    fin.log_events = raw_pinhole;
    fin.activity = activity;
    fin.valid = valid;
    for (const std::string& m : options.fusion_methods)
      fused.push_back(ToByte(Fuse(m, options.fusion, fin), valid));
  }
  totals->t_fuse += st.ElapsedSeconds();

  st = Timer();
  const std::string name = FrameName(job.index);
  cv::Mat rgb_out = rgb0.clone();
  cv::Mat black = cv::Mat::zeros(rgb_out.size(), rgb_out.type());
  black.copyTo(rgb_out, 255 - rgb_valid);
  WriteImageAtomic(ctx.out_dir + "/rgb/" + name, rgb_out);
  WriteImageAtomic(ctx.out_dir + "/events/" + name, events8);
  for (size_t m = 0; m < fused.size(); ++m)
    WriteImageAtomic(ctx.out_dir + "/fused_" + options.fusion_methods[m] + "/" + name, fused[m]);
  totals->t_write += st.ElapsedSeconds();
  return true;
}

// Steps 4-6 over every job, in parallel; per-thread totals merged in order.
FrameTotals ProcessFrames(FrameContext& ctx, std::vector<Job>* jobs) {
  int threads = 1;
#ifdef _OPENMP
  threads = omp_get_max_threads();
#endif
  std::vector<FrameTotals> per_thread(threads);
  std::exception_ptr failure;
  ProgressCounter progress("prepare", static_cast<int64_t>(jobs->size()));
#pragma omp parallel num_threads(threads)
  {
    const ScopedSink in_worker(progress.sink());  // the call's sink (core/call_context.h)
    int tid = 0;
#ifdef _OPENMP
    tid = omp_get_thread_num();
#endif
    std::unique_ptr<EventFrameReconstructor> recon;
#pragma omp for schedule(dynamic)
    for (size_t k = 0; k < jobs->size(); ++k) {
      if (failure) continue;
      try {
        if (Sink()->IsCancelled()) throw Cancelled();
        if (!ProcessFrame(ctx, (*jobs)[k], &recon, &per_thread[tid])) (*jobs)[k].no_events = true;
        progress.Step();
      } catch (...) {
#pragma omp critical(prepare_failure)
        if (!failure) failure = std::current_exception();
      }
    }
  }
  progress.Finish();
  if (failure) std::rethrow_exception(failure);
  FrameTotals total;
  for (const FrameTotals& t : per_thread) {
    total.t_read += t.t_read;
    total.t_recon += t.t_recon;
    total.t_remap += t.t_remap;
    total.t_fuse += t.t_fuse;
    total.t_write += t.t_write;
    total.events_read += t.events_read;
    total.events_out_of_sensor += t.events_out_of_sensor;
    total.frames_compensated += t.frames_compensated;
    total.events_compensated_out += t.events_compensated_out;
    total.compensated_deg.insert(total.compensated_deg.end(), t.compensated_deg.begin(),
                                 t.compensated_deg.end());
  }
  return total;
}

// --- 7. Frames-folder metadata -------------------------------------------------
void WriteFolderMetadata(const PrepareInputs& in, const std::vector<Job>& jobs,
                         const std::vector<std::string>& folder_names, const std::string& out_dir,
                         const std::string& source, PrepareSummary* summary) {
  std::vector<std::vector<std::string>> frames_rows, geo_rows;
  for (const Job& j : jobs) {
    if (j.no_events) {
      --summary->kept;
      ++summary->dropped["no_events"];
      continue;
    }
    const std::string name = FrameName(j.index);
    const bool ranged = std::isfinite(j.range_sigma_m);
    frames_rows.push_back({name, FormatDouble(j.t_s), ranged ? FormatDouble(j.range_m, 6) : "",
                           ranged ? FormatDouble(j.range_sigma_m, 4) : ""});
    const std::optional<GnssSample> g = InterpolateTrack(in.gnss, j.t_s);
    if (!g)
      throw Error(Str() << "frame time " << j.t_s << " outside the GNSS track", in.gnss_source);
    geo_rows.push_back({name, FormatDouble(g->geodetic.lat_deg, 12),
                        FormatDouble(g->geodetic.lon_deg, 12), FormatDouble(g->geodetic.alt_m, 6),
                        std::isfinite(g->h_acc_m) ? FormatDouble(g->h_acc_m, 6) : "",
                        std::isfinite(g->v_acc_m) ? FormatDouble(g->v_acc_m, 6) : ""});
  }
  if (summary->kept == 0) throw Error("no kept frame has events in its window", source);
  KalibrCamera pinhole_cam;
  pinhole_cam.name = "cam0";
  pinhole_cam.camera = in.pinhole0;
  for (const std::string& f : folder_names) {
    const std::string dir = out_dir + "/" + f;
    WriteCsvAtomic(dir + "/frames.csv", {"file", "t", "range", "range_sigma"}, frames_rows);
    WriteCsvAtomic(dir + "/geo.csv", {"file", "lat", "lon", "alt", "h_acc", "v_acc"}, geo_rows);
    WriteKalibrCamchain(dir + "/camera.yaml", {pinhole_cam});
    summary->folders.push_back(fs::absolute(dir).string());
  }
}

void WritePrepareJson(const PrepareOptions& options, const RecordingDescription& desc,
                      const PrepareInputs& in, const SpeedRate& speed, bool compensated,
                      size_t rotation_spans, const std::vector<std::string>& folder_names,
                      const PrepareSummary& summary, const std::string& out_dir) {
  const ReconstructionOptions& ro = options.reconstruction;
  nlohmann::json j;
  j["sequence"] = fs::absolute(desc.path).string();
  j["recording"] = {{"kind", RecordingKindName(desc.kind)},
                    {"files", desc.files},
                    {"calibration", desc.calibration_source},
                    {"notes", desc.notes}};
  j["rgb_frames"] = summary.rgb_frames;
  j["kept"] = summary.kept;
  j["dropped"] = summary.dropped;
  j["events_read"] = summary.events_read;
  j["events_out_of_sensor"] = summary.events_out_of_sensor;
  j["events_bad_polarity"] = summary.events_bad_polarity;
  j["speed_normalised_time"] = {{"enabled", speed.enabled()},
                                {"reference_speed_m_s", speed.reference_speed()},
                                {"min_rate", options.min_time_rate}};
  j["rotation_compensation"] = {
      {"enabled", compensated},
      {"frames", summary.frames_rotation_compensated},
      {"events_moved_out", summary.events_compensated_out},
      {"median_largest_rotation_deg", summary.median_compensated_rotation_deg}};
  j["flight_duration_s"] = summary.flight_duration_s;
  j["seconds"] = summary.seconds;
  j["total_seconds"] = summary.total_seconds;
  j["folders"] = folder_names;
  j["reconstruction"] = {{"method", ro.method},       {"window_s", ro.window_s},
                         {"history_s", ro.history_s}, {"contrast_threshold", ro.contrast_threshold},
                         {"cutoff_hz", ro.cutoff_hz}, {"cutoff_events", ro.cutoff_events}};
  j["filters"] = {{"max_rate_rad_s", options.rotation.max_rate_rad_s},
                  {"rotation_guard_s", options.rotation.guard_s},
                  {"rotation_spans", rotation_spans},
                  {"min_agl_m", options.altitude.min_agl_m},
                  {"spacing_m", options.downsample.spacing_m},
                  {"range_source", in.range.empty() ? "gnss" : "range finder"}};
  j["fusion"] = options.fusion_methods;
  WriteTextFileAtomic(out_dir + "/prepare.json", j.dump(2) + "\n");
}

}  // namespace

PrepareSummary Prepare(const PrepareOptions& options, Recording& rec, const std::string& out_dir) {
  std::string error;
  if (!options.Check(&error)) throw Error("prepare options: " + error);
  const Timer total_timer;
  PrepareSummary summary;
  for (const char* r : {"no_gnss", "no_events", "rotation", "altitude", "spacing", "max_frames"})
    summary.dropped[r] = 0;
  const RecordingDescription desc = rec.Describe();
  const std::string& source = desc.path;

  Timer timer;
  PrepareInputs in = ReadInputs(options, rec, &summary);
  std::unique_ptr<GyroRotations> gyro;
  std::unique_ptr<EventRotationWarper> warper;
  if (options.rotation_compensation) {
    if (in.imu.empty()) {
      LogWarning("prepare", Str() << "no IMU samples in " << source
                                  << ": events are not rotation-compensated");
    } else {
      const Eigen::Quaterniond cam_from_imu = in.cams[0].cam_from_imu
                                                  ? in.cams[0].cam_from_imu->rotation
                                                  : Eigen::Quaterniond::Identity();
      gyro = std::make_unique<GyroRotations>(in.imu, cam_from_imu, options.gyro_smoothing_s);
      warper = std::make_unique<EventRotationWarper>(in.cam0);
    }
  }
  summary.seconds["read_inputs"] = timer.ElapsedSeconds();

  timer = Timer();
  std::vector<TimeSpan> rotation_spans;
  std::vector<Job> jobs = SelectFrames(options, in, source, &summary, &rotation_spans);
  summary.seconds["filters"] = timer.ElapsedSeconds();

  std::vector<std::string> folder_names = {"rgb", "events"};
  for (const std::string& m : options.fusion_methods) folder_names.push_back("fused_" + m);
  CreatedFolders created;  // removed again if the run fails
  for (const std::string& f : folder_names) created.Create(out_dir + "/" + f);

  const SpeedRate speed(options, in, jobs);
  FrameContext ctx{options, rec, in, out_dir, speed, gyro.get(), warper.get(), {}, {}, {}};
  ctx.undistort_map = UndistortMap(in.cam0, in.pinhole0);
  ApplyRemap(cv::Mat(in.cam0.height, in.cam0.width, CV_8U, cv::Scalar(0)), ctx.undistort_map,
             &ctx.undistort_valid);
  FrameTotals totals = ProcessFrames(ctx, &jobs);
  summary.events_read = totals.events_read;
  summary.events_out_of_sensor = totals.events_out_of_sensor;
  {
    const EventDefects defects = in.reader->Defects();
    ReportEventDefects(defects, in.info.geometry, totals.events_out_of_sensor,
                       {in.cam0.width, in.cam0.height}, options.strict, source);
    summary.events_out_of_sensor += defects.outside_sensor;
    summary.events_bad_polarity = defects.bad_polarity;
  }
  summary.frames_rotation_compensated = totals.frames_compensated;
  summary.events_compensated_out = totals.events_compensated_out;
  // Thread-summed times (CPU seconds across workers).
  summary.seconds["events_read"] = totals.t_read;
  summary.seconds["reconstruction"] = totals.t_recon;
  summary.seconds["remap"] = totals.t_remap;
  summary.seconds["fusion"] = totals.t_fuse;
  summary.seconds["write_images"] = totals.t_write;

  timer = Timer();
  WriteFolderMetadata(in, jobs, folder_names, out_dir, source, &summary);
  summary.seconds["write_metadata"] = timer.ElapsedSeconds();
  summary.total_seconds = total_timer.ElapsedSeconds();
  std::vector<double>& deg = totals.compensated_deg;
  if (!deg.empty()) {
    std::nth_element(deg.begin(), deg.begin() + deg.size() / 2, deg.end());
    summary.median_compensated_rotation_deg = deg[deg.size() / 2];
  }
  if (warper)
    LogInfo("prepare",
            Str() << "rotation compensation: " << summary.frames_rotation_compensated << " of "
                  << summary.kept << " frames, median largest rotation removed "
                  << summary.median_compensated_rotation_deg << " deg, "
                  << summary.events_compensated_out << " events moved out of the sensor");
  // Described again: some notes (the Bayer decision) come from reading frames.
  WritePrepareJson(options, rec.Describe(), in, speed, warper != nullptr, rotation_spans.size(),
                   folder_names, summary, out_dir);
  created.Keep();
  LogInfo("prepare", summary.BriefReport());
  return summary;
}

PrepareSummary Prepare(const PrepareOptions& options, const std::string& recording_path,
                       const std::string& out_dir) {
  std::string error;
  if (!options.Check(&error)) throw Error("prepare options: " + error);
  const std::unique_ptr<Recording> rec = OpenRecording(recording_path, options.recording);
  return Prepare(options, *rec, out_dir);
}

}  // namespace evortho
