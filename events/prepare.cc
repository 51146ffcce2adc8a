#include "events/prepare.h"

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
#include "events/motion_compensation.h"
#include "events/remap.h"
#include "io/csv.h"
#include "io/event_reader.h"
#include "io/gnss.h"
#include "io/image_io.h"
#include "io/kalibr.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

struct RgbFrame {
  std::string file;  // path relative to SEQ/rgb
  double t_s = 0;
};

std::vector<RgbFrame> ReadRgbFrames(const std::string& seq_dir) {
  const std::string path = seq_dir + "/rgb/frames.csv";
  if (!fs::exists(path)) throw Error("missing RGB frame list", path);
  const CsvTable table = CsvTable::Read(path);
  const int cf = table.Column("file"), ct = table.Column("t");
  std::vector<RgbFrame> frames;
  for (size_t r = 0; r < table.NumRows(); ++r) {
    RgbFrame f{table.GetString(r, cf), table.GetDouble(r, ct)};
    if (!frames.empty() && f.t_s <= frames.back().t_s) {
      throw Error("frame times must increase (" + table.Where(r, ct) + ")", path, "t");
    }
    frames.push_back(f);
  }
  if (frames.empty()) throw Error("no RGB frames", path);
  return frames;
}

std::vector<ImuRateSample> ReadImu(const std::string& path) {
  const CsvTable table = CsvTable::Read(path);
  const int ct = table.Column("t"), cx = table.Column("wx"),
            cy = table.Column("wy"), cz = table.Column("wz");
  std::vector<ImuRateSample> imu(table.NumRows());
  for (size_t r = 0; r < table.NumRows(); ++r) {
    imu[r].t_s = table.GetDouble(r, ct);
    imu[r].omega_rad_s = Eigen::Vector3d(table.GetDouble(r, cx), table.GetDouble(r, cy),
                                         table.GetDouble(r, cz));
    if (r > 0 && imu[r].t_s < imu[r - 1].t_s) {
      throw Error("IMU times must not decrease (" + table.Where(r, ct) + ")", path, "t");
    }
  }
  return imu;
}

std::vector<RangeSample> ReadRange(const std::string& path) {
  const CsvTable table = CsvTable::Read(path);
  const int ct = table.Column("t"), cr = table.Column("range_m");
  std::vector<RangeSample> range(table.NumRows());
  for (size_t r = 0; r < table.NumRows(); ++r) {
    range[r].t_s = table.GetDouble(r, ct);
    // Empty / NaN cells are "no return", filtered by the altitude stage.
    range[r].range_m = table.GetDoubleOr(r, cr, NAN);
    if (r > 0 && range[r].t_s < range[r - 1].t_s) {
      throw Error("range times must not decrease (" + table.Where(r, ct) + ")", path, "t");
    }
  }
  return range;
}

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

// A kept frame and what it needs.
struct Job {
  int index = 0;  // output index
  RgbFrame frame;
  double range_m = 0;
  bool no_events = false;  // set when its window held no event (stream gap)
};

}  // namespace

bool PrepareOptions::Check(std::string* error) const {
  if (!rotation.Check(error) || !altitude.Check(error) || !downsample.Check(error) ||
      !reconstruction.Check(error) || !fusion.Check(error)) {
    return false;
  }
  for (const std::string& m : fusion_methods) {
    const auto& names = FusionMethodNames();
    if (std::find(names.begin(), names.end(), m) == names.end()) {
      *error = "unknown fusion method '" + m + "'";
      return false;
    }
  }
  if (!(range_median_s >= 0) || max_frames < 0) {
    *error = "range_median_s and max_frames must be >= 0";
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
  s << "), " << events_read << " events read, " << total_seconds << " s for "
    << flight_duration_s << " s of flight";
  return s;
}

PrepareSummary Prepare(const PrepareOptions& options, const std::string& seq_dir,
                       const std::string& out_dir) {
  std::string error;
  if (!options.Check(&error)) throw Error("prepare options: " + error);
  if (!fs::is_directory(seq_dir)) throw Error("sequence folder not found", seq_dir);
  const Timer total_timer;
  PrepareSummary summary;
  for (const char* r : {"no_gnss", "no_events", "rotation", "altitude", "spacing", "max_frames"})
    summary.dropped[r] = 0;

  // --- Inputs --------------------------------------------------------------
  Timer timer;
  const std::string calib_path = seq_dir + "/calib.yaml";
  if (!fs::exists(calib_path)) throw Error("missing calibration", calib_path);
  const std::vector<KalibrCamera> cams = ReadKalibrCamchain(calib_path);
  if (cams.size() < 2) throw Error("needs cam0 (events) and cam1 (RGB)", calib_path, "cam1");
  if (!cams[1].cn_from_cnm1) throw Error("cam1 needs T_cn_cnm1 (cam1_from_cam0)", calib_path, "cam1.T_cn_cnm1");
  const Camera cam0 = cams[0].camera;
  const Camera cam1 = cams[1].camera;
  const Rigid3d cam1_from_cam0 = *cams[1].cn_from_cnm1;
  const Camera pinhole0 = PinholeOf(cam0);

  const std::vector<RgbFrame> frames = ReadRgbFrames(seq_dir);
  summary.rgb_frames = static_cast<int>(frames.size());
  summary.flight_duration_s = frames.back().t_s - frames.front().t_s;

  const std::string gnss_path = seq_dir + "/gnss.csv";
  if (!fs::exists(gnss_path)) throw Error("missing GNSS track", gnss_path);
  const GnssFile gnss = ReadGnssFile(gnss_path);
  if (gnss.kind != GnssFile::Kind::kTrack || gnss.track.empty()) {
    throw Error("expected a GNSS track with column t", gnss_path, "t");
  }
  const SiteFrame site(gnss.track.front().geodetic);
  std::vector<TrackSample> track;
  for (const GnssSample& g : gnss.track) track.push_back({g.t_s, site.EnuFromGeodetic(g.geodetic)});

  std::vector<ImuRateSample> imu;
  const std::string imu_path = seq_dir + "/imu.csv";
  if (!options.skip_rotation_filter) {
    if (!fs::exists(imu_path)) throw Error("missing IMU (needed by the rotation filter)", imu_path);
    imu = ReadImu(imu_path);
  } else if (options.rotation_compensation && fs::exists(imu_path)) {
    imu = ReadImu(imu_path);
  }
  std::unique_ptr<GyroRotations> gyro;
  std::unique_ptr<EventRotationWarper> warper;
  if (options.rotation_compensation) {
    if (imu.empty()) {
      LogWarning("prepare", Str() << "no IMU samples (" << imu_path
                                  << "): events are not rotation-compensated");
    } else {
      const Eigen::Quaterniond cam_from_imu =
          cams[0].cam_from_imu ? cams[0].cam_from_imu->rotation : Eigen::Quaterniond::Identity();
      gyro = std::make_unique<GyroRotations>(imu, cam_from_imu);
      warper = std::make_unique<EventRotationWarper>(cam0);
    }
  }
  std::vector<double> compensated_deg;
  std::vector<RangeSample> range;
  const std::string range_path = seq_dir + "/range.csv";
  if (fs::exists(range_path)) {
    range = ReadRange(range_path);
  } else {
    LogWarning("prepare", "no range.csv: altitude from GNSS above take-off, remap at that height");
  }

  std::unique_ptr<EventReader> reader = OpenEventReader(seq_dir);
  const EventStreamInfo info = reader->Info();
  if (info.geometry.width != cam0.width || info.geometry.height != cam0.height) {
    throw Error(Str() << "event sensor is " << info.geometry.width << "x" << info.geometry.height
                      << " but calib.yaml cam0 is " << cam0.width << "x" << cam0.height,
                calib_path, "cam0.resolution");
  }
  summary.seconds["read_inputs"] = timer.ElapsedSeconds();

  // --- 1-3. Filters and downsampling ---------------------------------------
  timer = Timer();
  const std::vector<TimeSpan> rotation_spans =
      options.skip_rotation_filter ? std::vector<TimeSpan>{}
                                   : RotationRejectSpans(options.rotation, imu);
  const AltitudeFilter altitude(options.altitude, range, track);
  const TrackInterpolator interp(track, options.downsample.gnss_smoothing_s,
                                 options.downsample.horizontal);
  const double w_s = options.reconstruction.window_s;
  std::vector<size_t> candidates;
  for (size_t i = 0; i < frames.size(); ++i) {
    const double t = frames[i].t_s;
    if (!interp.Covers(t)) {
      ++summary.dropped["no_gnss"];
    } else if (t - w_s < info.t_first_us * 1e-6 || t > info.t_last_us * 1e-6) {
      ++summary.dropped["no_events"];
    } else if (InSpans(rotation_spans, t)) {
      ++summary.dropped["rotation"];
    } else if (!options.skip_altitude_filter && !altitude.At(t).keep) {
      ++summary.dropped["altitude"];
    } else {
      candidates.push_back(i);
    }
  }
  std::vector<size_t> kept;
  if (options.skip_downsampling) {
    kept = candidates;
  } else {
    std::vector<double> times;
    for (size_t i : candidates) times.push_back(frames[i].t_s);
    for (size_t k : SelectBySpacing(options.downsample, interp, times)) kept.push_back(candidates[k]);
    summary.dropped["spacing"] = static_cast<int>(candidates.size() - kept.size());
  }
  if (options.max_frames > 0 && static_cast<int>(kept.size()) > options.max_frames) {
    summary.dropped["max_frames"] = static_cast<int>(kept.size()) - options.max_frames;
    kept.resize(options.max_frames);
  }
  summary.kept = static_cast<int>(kept.size());
  LogInfo("prepare", Str() << "filters: " << kept.size() << " of " << frames.size()
                           << " frames kept (" << rotation_spans.size()
                           << " rotation spans, take-off altitude "
                           << altitude.takeoff_up_m() << " m in the site frame)");
  if (kept.empty()) throw Error("no frame survives the filters", seq_dir);
  std::vector<Job> jobs;
  for (size_t k = 0; k < kept.size(); ++k) {
    Job j;
    j.index = static_cast<int>(k);
    j.frame = frames[kept[k]];
    j.range_m = MedianRange(range, j.frame.t_s, options.range_median_s);
    if (!std::isfinite(j.range_m)) j.range_m = altitude.At(j.frame.t_s).agl_m;
    if (!(j.range_m > 0.5)) throw Error(Str() << "no usable ground distance at t = " << j.frame.t_s, range_path);
    jobs.push_back(j);
  }
  summary.seconds["filters"] = timer.ElapsedSeconds();

  // --- Output folders --------------------------------------------------------
  std::vector<std::string> folder_names = {"rgb", "events"};
  for (const std::string& m : options.fusion_methods) folder_names.push_back("fused_" + m);
  for (const std::string& f : folder_names) {
    std::error_code ec;
    fs::create_directories(out_dir + "/" + f, ec);
    if (ec) throw Error("cannot create output folder: " + ec.message(), out_dir + "/" + f);
  }

  // --- 4-6. Per frame: reconstruction, remap, fusion ----------------------------
  const ReconstructionOptions& ro = options.reconstruction;
  const cv::Mat undistort_map = UndistortMap(cam0, pinhole0);
  cv::Mat undistort_valid;
  ApplyRemap(cv::Mat(cam0.height, cam0.width, CV_8U, cv::Scalar(0)), undistort_map, &undistort_valid);
  std::mutex reader_mutex;
  // Speed-normalised time for the filters (MotionClock): horizontal speed
  // over +-0.5 s of GNSS track, relative to the median of the kept frames.
  const bool speed_clock = options.speed_normalised_time && (ro.method == "hpf" || ro.method == "hpf2");
  auto speed_at = [&](double t) {
    double a = t - 0.5, b = t + 0.5;
    while (!interp.Covers(a) && a < t) a += 0.05;
    while (!interp.Covers(b) && b > t) b -= 0.05;
    if (!(b > a)) return 0.0;
    const Eigen::Vector3d d = interp.PositionAt(b) - interp.PositionAt(a);
    return std::hypot(d.x(), d.y()) / (b - a);
  };
  double reference_speed = 0;
  if (speed_clock) {
    std::vector<double> speeds;
    for (const Job& j : jobs) speeds.push_back(speed_at(j.frame.t_s));
    std::nth_element(speeds.begin(), speeds.begin() + speeds.size() / 2, speeds.end());
    reference_speed = speeds[speeds.size() / 2];
    LogInfo("prepare", Str() << "speed-normalised filter time: reference speed " << reference_speed
                             << " m/s (median of the kept frames), rate clamped to ["
                             << options.min_time_rate << ", " << 1 / options.min_time_rate << "]");
  }
  const double min_rate = options.min_time_rate;
  const std::function<double(double)> time_rate = [&](double t) {
    if (!(reference_speed > 0)) return 1.0;
    return std::clamp(speed_at(t) / reference_speed, min_rate, 1 / min_rate);
  };
  std::exception_ptr failure;
  double t_read = 0, t_recon = 0, t_remap = 0, t_fuse = 0, t_write = 0;
  ProgressCounter progress("prepare", static_cast<int64_t>(jobs.size()));
  const int64_t span_us = static_cast<int64_t>(std::llround(
      (ro.IsStateful() ? ro.history_s + ro.window_s : ro.window_s) * 1e6));
  const int64_t window_us = static_cast<int64_t>(std::llround(ro.window_s * 1e6));

#pragma omp parallel
  {
    std::unique_ptr<EventFrameReconstructor> recon;
    std::vector<Event> events;
#pragma omp for schedule(dynamic) reduction(+ : t_read, t_recon, t_remap, t_fuse, t_write)
    for (size_t k = 0; k < jobs.size(); ++k) {
      if (failure) continue;
      try {
        if (Sink().IsCancelled()) throw Cancelled();
        const Job& job = jobs[k];
        Timer st;
        const int64_t t_end_us = static_cast<int64_t>(std::llround(job.frame.t_s * 1e6)) + window_us / 2;
        int64_t t_begin_us = t_end_us - span_us;
        int64_t t_read_end_us = t_end_us + (ro.NeedsFuture() ? span_us - window_us : 0);
        std::optional<MotionClock> clock;
        if (speed_clock) {
          clock.emplace(time_rate, 1e-6 * t_end_us, 1e-6 * (t_end_us - t_begin_us),
                        1e-6 * (t_read_end_us - t_end_us));
          t_begin_us = static_cast<int64_t>(std::floor(clock->begin_s() * 1e6));
          t_read_end_us = static_cast<int64_t>(std::ceil(clock->end_s() * 1e6));
        }
        events.clear();
        {
          std::lock_guard<std::mutex> lock(reader_mutex);
          reader->ReadWindow(t_begin_us, t_read_end_us, &events);
        }
        // Events outside the sensor would corrupt the per-pixel state.
        const size_t n_before = events.size();
        events.erase(std::remove_if(events.begin(), events.end(),
                                    [&](const Event& e) { return e.x >= cam0.width || e.y >= cam0.height; }),
                     events.end());
#pragma omp atomic
        summary.events_read += static_cast<int64_t>(n_before);
#pragma omp atomic
        summary.events_out_of_sensor += static_cast<int64_t>(n_before - events.size());
        if (warper && gyro->Covers(1e-6 * t_begin_us, 1e-6 * t_read_end_us)) {
          const RotationCompensationSummary rc = warper->Warp(*gyro, t_end_us, &events);
#pragma omp critical(prepare_compensation)
          {
            ++summary.frames_rotation_compensated;
            summary.events_compensated_out += static_cast<int64_t>(rc.left_sensor);
            compensated_deg.push_back(rc.max_angle_deg);
          }
        }
        t_read += st.ElapsedSeconds();
        // A stream gap (e.g. events recorded only around some frames): no
        // event frame can be made here; the frame is dropped, not faked.
        const bool window_empty = std::none_of(events.begin(), events.end(), [&](const Event& e) {
          return e.t_us >= t_end_us - window_us && e.t_us <= t_end_us;
        });
        if (window_empty) {
          jobs[k].no_events = true;
          progress.Step();
          continue;
        }

        // Activity: events of the last window, per pixel (real time).
        std::vector<Event> last;
        for (const Event& e : events)
          if (e.t_us >= t_end_us - window_us && e.t_us <= t_end_us) last.push_back(e);
        int64_t t_render_us = t_end_us;
        if (clock) {
          clock->Apply(&events);
          t_render_us = static_cast<int64_t>(std::llround(1e6 * clock->TauAt(1e-6 * t_end_us)));
        }

        // Reconstruction in the sensor geometry.
        st = Timer();
        if (!recon) recon = MakeReconstructor(ro, cam0.width, cam0.height);
        recon->Reset();
        if (ro.NeedsFrames()) {
          // RGB frames inside the span, remapped into the distorted sensor,
          // interleaved with the events in time.
          size_t next = 0;
          for (const RgbFrame& f : frames) {
            const int64_t tf = static_cast<int64_t>(std::llround(f.t_s * 1e6));
            if (tf < t_begin_us || tf > t_end_us) continue;
            size_t upto = next;
            while (upto < events.size() && events[upto].t_us < tf) ++upto;
            recon->AddEvents(events.data() + next, upto - next);
            next = upto;
            double d = MedianRange(range, f.t_s, options.range_median_s);
            if (!std::isfinite(d)) d = job.range_m;
            const cv::Mat gray = ToGray8(ReadImage(seq_dir + "/rgb/" + f.file));
            const cv::Mat in0 = ApplyRemap(ToFloat01(gray), GroundPlaneRemapMap(cam0, cam1, cam1_from_cam0, d));
            cv::Mat log_frame;
            cv::log(cv::max(in0, 1.0 / 255.0), log_frame);
            recon->AddLogFrame(tf, log_frame);
          }
          recon->AddEvents(events.data() + next, events.size() - next);
        } else {
          recon->AddEvents(events.data(), events.size());
        }
        const cv::Mat raw = recon->Render(t_render_us);
        const cv::Mat raw_pinhole = ApplyRemap(raw, undistort_map);
        const cv::Mat events8 = NormalizeContrast(raw_pinhole, ro.percentile_low, ro.percentile_high, undistort_valid);
        const cv::Mat activity = ApplyRemap(EventCountImage(last, cam0.width, cam0.height), undistort_map);
        t_recon += st.ElapsedSeconds();

        // RGB remap into the undistorted event camera.
        st = Timer();
        const cv::Mat rgb_src = ReadImage(seq_dir + "/rgb/" + job.frame.file);
        cv::Mat rgb_bgr;
        if (rgb_src.channels() == 1) cv::cvtColor(rgb_src, rgb_bgr, cv::COLOR_GRAY2BGR);
        else rgb_bgr = rgb_src;
        if (rgb_bgr.depth() != CV_8U) rgb_bgr.convertTo(rgb_bgr, CV_8U, 1.0 / 257.0);
        if (rgb_bgr.cols != cam1.width || rgb_bgr.rows != cam1.height) {
          throw Error(Str() << "image is " << rgb_bgr.cols << "x" << rgb_bgr.rows << ", calib.yaml cam1 is "
                            << cam1.width << "x" << cam1.height, seq_dir + "/rgb/" + job.frame.file);
        }
        cv::Mat rgb_valid;
        const cv::Mat rgb0 = ApplyRemap(rgb_bgr, GroundPlaneRemapMap(pinhole0, cam1, cam1_from_cam0, job.range_m), &rgb_valid);
        cv::Mat valid;
        cv::bitwise_and(rgb_valid, undistort_valid, valid);
        t_remap += st.ElapsedSeconds();

        // Fusion.
        st = Timer();
        std::vector<cv::Mat> fused;
        if (!options.fusion_methods.empty()) {
          FusionInputs in;
          in.rgb = ToFloat01(rgb0);
          in.pan = ToFloat01(events8);
          in.log_events = raw_pinhole;
          in.activity = activity;
          in.valid = valid;
          for (const std::string& m : options.fusion_methods) fused.push_back(ToByte(Fuse(m, options.fusion, in), valid));
        }
        t_fuse += st.ElapsedSeconds();

        st = Timer();
        const std::string name = FrameName(job.index);
        cv::Mat rgb_out = rgb0.clone();
        cv::Mat black = cv::Mat::zeros(rgb_out.size(), rgb_out.type());
        black.copyTo(rgb_out, 255 - rgb_valid);
        WriteImageAtomic(out_dir + "/rgb/" + name, rgb_out);
        WriteImageAtomic(out_dir + "/events/" + name, events8);
        for (size_t m = 0; m < fused.size(); ++m)
          WriteImageAtomic(out_dir + "/fused_" + options.fusion_methods[m] + "/" + name, fused[m]);
        t_write += st.ElapsedSeconds();
        progress.Step();
      } catch (...) {
#pragma omp critical(prepare_failure)
        if (!failure) failure = std::current_exception();
      }
    }
  }
  progress.Finish();
  if (failure) std::rethrow_exception(failure);
  // Thread-summed times (CPU seconds across workers).
  summary.seconds["events_read"] = t_read;
  summary.seconds["reconstruction"] = t_recon;
  summary.seconds["remap"] = t_remap;
  summary.seconds["fusion"] = t_fuse;
  summary.seconds["write_images"] = t_write;

  // --- 7. Frames-folder metadata ----------------------------------------------
  timer = Timer();
  std::vector<std::vector<std::string>> frames_rows, geo_rows;
  for (const Job& j : jobs) {
    if (j.no_events) {
      --summary.kept;
      ++summary.dropped["no_events"];
      continue;
    }
    const std::string name = FrameName(j.index);
    frames_rows.push_back({name, FormatDouble(j.frame.t_s)});
    const std::optional<GnssSample> g = InterpolateTrack(gnss.track, j.frame.t_s);
    if (!g) throw Error(Str() << "frame time " << j.frame.t_s << " outside the GNSS track", gnss_path);
    geo_rows.push_back({name, FormatDouble(g->geodetic.lat_deg, 12), FormatDouble(g->geodetic.lon_deg, 12),
                        FormatDouble(g->geodetic.alt_m, 6),
                        std::isfinite(g->h_acc_m) ? FormatDouble(g->h_acc_m, 6) : "",
                        std::isfinite(g->v_acc_m) ? FormatDouble(g->v_acc_m, 6) : ""});
  }
  if (summary.kept == 0) throw Error("no kept frame has events in its window", seq_dir);
  KalibrCamera pinhole_cam;
  pinhole_cam.name = "cam0";
  pinhole_cam.camera = pinhole0;
  for (const std::string& f : folder_names) {
    const std::string dir = out_dir + "/" + f;
    WriteCsvAtomic(dir + "/frames.csv", {"file", "t"}, frames_rows);
    WriteCsvAtomic(dir + "/geo.csv", {"file", "lat", "lon", "alt", "h_acc", "v_acc"}, geo_rows);
    WriteKalibrCamchain(dir + "/camera.yaml", {pinhole_cam});
    summary.folders.push_back(fs::absolute(dir).string());
  }
  summary.seconds["write_metadata"] = timer.ElapsedSeconds();
  summary.total_seconds = total_timer.ElapsedSeconds();
  if (!compensated_deg.empty()) {
    std::nth_element(compensated_deg.begin(), compensated_deg.begin() + compensated_deg.size() / 2,
                     compensated_deg.end());
    summary.median_compensated_rotation_deg = compensated_deg[compensated_deg.size() / 2];
  }
  if (warper)
    LogInfo("prepare", Str() << "rotation compensation: " << summary.frames_rotation_compensated << " of "
                             << summary.kept << " frames, median largest rotation removed "
                             << summary.median_compensated_rotation_deg << " deg, "
                             << summary.events_compensated_out << " events moved out of the sensor");

  nlohmann::json j;
  j["sequence"] = fs::absolute(seq_dir).string();
  j["rgb_frames"] = summary.rgb_frames;
  j["kept"] = summary.kept;
  j["dropped"] = summary.dropped;
  j["events_read"] = summary.events_read;
  j["events_out_of_sensor"] = summary.events_out_of_sensor;
  j["speed_normalised_time"] = {{"enabled", speed_clock}, {"reference_speed_m_s", reference_speed},
                                {"min_rate", options.min_time_rate}};
  j["rotation_compensation"] = {{"enabled", warper != nullptr},
                                {"frames", summary.frames_rotation_compensated},
                                {"events_moved_out", summary.events_compensated_out},
                                {"median_largest_rotation_deg", summary.median_compensated_rotation_deg}};
  j["flight_duration_s"] = summary.flight_duration_s;
  j["seconds"] = summary.seconds;
  j["total_seconds"] = summary.total_seconds;
  j["folders"] = folder_names;
  j["reconstruction"] = {{"method", ro.method}, {"window_s", ro.window_s}, {"history_s", ro.history_s},
                         {"contrast_threshold", ro.contrast_threshold}, {"cutoff_hz", ro.cutoff_hz},
                         {"cutoff_events", ro.cutoff_events}};
  j["filters"] = {{"max_rate_rad_s", options.rotation.max_rate_rad_s}, {"rotation_guard_s", options.rotation.guard_s},
                  {"rotation_spans", rotation_spans.size()}, {"min_agl_m", options.altitude.min_agl_m},
                  {"spacing_m", options.downsample.spacing_m},
                  {"range_source", range.empty() ? "gnss" : "range.csv"}};
  j["fusion"] = options.fusion_methods;
  const std::string json_path = out_dir + "/prepare.json";
  WriteTextFileAtomic(json_path, j.dump(2) + "\n");
  LogInfo("prepare", summary.BriefReport());
  return summary;
}

}  // namespace evortho
