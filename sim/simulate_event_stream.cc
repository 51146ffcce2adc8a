// Simulate step: the event stream, rendered at an adaptive rate inside the
// event windows, and its preview (sim/simulate_internal.h).
#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "core/logging.h"
#include "io/event_raw.h"
#include "io/events_h5.h"
#include "io/image_io.h"
#include "sim/simulate_internal.h"

namespace evortho::sim_internal {
namespace {

// truth/event_count.png: white background, ON counts towards red, OFF
// towards blue, scaled at the 95th percentile of the non-zero counts.
void WriteEventCountPreview(const cv::Mat& count_on, const cv::Mat& count_off,
                            const std::string& out_dir, double preview_t, double preview_half) {
  const cv::Size size = count_on.size();
  std::vector<float> all;
  for (const cv::Mat* m : {&count_on, &count_off}) {
    for (int r = 0; r < m->rows; ++r) {
      for (int c = 0; c < m->cols; ++c) {
        if (m->at<float>(r, c) > 0) all.push_back(m->at<float>(r, c));
      }
    }
  }
  float scale = 1;
  if (!all.empty()) {
    std::nth_element(all.begin(), all.begin() + all.size() * 95 / 100, all.end());
    scale = std::max(1.0f, all[all.size() * 95 / 100]);
  }
  cv::Mat img(size, CV_8UC3);
  for (int r = 0; r < img.rows; ++r) {
    for (int c = 0; c < img.cols; ++c) {
      // White background, ON towards red, OFF towards blue.
      const float a = std::min(1.0f, count_on.at<float>(r, c) / scale);
      const float b = std::min(1.0f, count_off.at<float>(r, c) / scale);
      img.at<cv::Vec3b>(r, c) = cv::Vec3b(static_cast<uint8_t>(255 * (1 - a)),
                                          static_cast<uint8_t>(255 * (1 - a) * (1 - b)),
                                          static_cast<uint8_t>(255 * (1 - b)));
    }
  }
  WriteImageAtomic(out_dir + "/truth/event_count.png", img);
  LogInfo("simulate", Str() << "truth/event_count.png: events within +-" << preview_half * 1e3
                            << " ms of t = " << preview_t << " s");
}

}  // namespace

std::vector<std::pair<double, double>> EventWindows(const SimulatorOptions& o,
                                                    const std::vector<double>& frame_t,
                                                    double duration) {
  std::vector<std::pair<double, double>> w;
  if (o.event_window_s <= 0) {
    w.emplace_back(0.0, duration);
    return w;
  }
  for (size_t k = 0; k < frame_t.size(); k += o.event_window_every) {
    const double a = std::max(0.0, frame_t[k] - 0.5 * o.event_window_s);
    const double b = std::min(duration, frame_t[k] + 0.5 * o.event_window_s);
    if (!w.empty() && a <= w.back().second) {
      w.back().second = std::max(w.back().second, b);
    } else {
      w.emplace_back(a, b);
    }
  }
  return w;
}

double PreviewTime(const SimulatorOptions& o, const SimFlight& flight,
                   const std::vector<double>& frame_t) {
  const double duration = flight.duration_s();
  double preview_t = -1;
  double line_mid = 0.5 * duration;
  for (const SimFlightSegment& seg : flight.segments()) {
    if (seg.label == "line 0") {
      line_mid = seg.t0 + 0.5 * seg.duration;
      break;
    }
  }
  double best = 1e30;
  for (size_t k = 0; k < frame_t.size(); ++k) {
    if (o.event_window_s > 0 && k % o.event_window_every != 0) continue;
    if (std::abs(frame_t[k] - line_mid) < best) {
      best = std::abs(frame_t[k] - line_mid);
      preview_t = frame_t[k];
    }
  }
  return preview_t;
}

void WriteEventStream(const SimulatorOptions& o, const SimScene& scene,
                      const std::vector<SimSyncRecord>& sync, const std::vector<double>& frame_t,
                      const std::string& out_dir, SimulateSummary* out) {
  const SimFlight& flight = scene.flight();
  const Camera cam0 = SimEventCamera(o);
  const double duration = flight.duration_s();
  SimRenderer ev_renderer(scene.world(), scene.radiance(), cam0, SimLightFromName(o.light));
  SimulateSummary& summary = *out;
  EventsH5Writer writer(out_dir + "/events.h5", EventGeometry{cam0.width, cam0.height});
  // The event camera records the sync pulses as external triggers on its
  // own clock, which is the synchronised clock.
  std::vector<Trigger> triggers;
  for (const SimSyncRecord& rec : sync) {
    if (rec.clock.sensor != "events") continue;
    for (double t : rec.local_t_s) {
      Trigger tr;
      tr.t_us = static_cast<int64_t>(std::llround(t * 1e6));
      tr.value = 1;
      tr.id = 0;
      triggers.push_back(tr);
    }
  }
  writer.AddTriggers(triggers);
  std::vector<Event> all_events;  // only for write_raw
  SimEventSensor sensor(cam0.width, cam0.height, o.events, o.seed * 7 + 3);
  const auto windows = EventWindows(o, frame_t, duration);
  double total = 0;
  for (const auto& w : windows) total += w.second - w.first;
  summary.event_time_s = total;
  ProgressCounter progress("simulate events", static_cast<int64_t>(std::ceil(total * 1000)));
  std::vector<Event> buffer;
  int64_t done_ms = 0;
  double simulated = 0;
  // Preview: event counts within +-25 ms of a frame in the middle of the
  // first survey line (one that has an event window).
  const double preview_t = PreviewTime(o, flight, frame_t);
  const double preview_half =
      std::min(0.025, o.event_window_s > 0 ? 0.5 * o.event_window_s : 0.025);
  cv::Mat count_on = cv::Mat::zeros(cam0.height, cam0.width, CV_32F);
  cv::Mat count_off = cv::Mat::zeros(cam0.height, cam0.width, CV_32F);
  auto accumulate_preview = [&](const std::vector<Event>& ev) {
    const int64_t a = static_cast<int64_t>(std::llround((preview_t - preview_half) * 1e6));
    const int64_t b = static_cast<int64_t>(std::llround((preview_t + preview_half) * 1e6));
    for (const Event& e : ev) {
      if (e.t_us < a || e.t_us >= b) continue;
      (e.p ? count_on : count_off).at<float>(e.y, e.x) += 1;
    }
  };
  for (const auto& w : windows) {
    double t = w.first;
    Rigid3d pose = flight.WorldFromCam0(t);
    sensor.Reset(ev_renderer.RenderLuminance(pose, t), t);
    ++summary.event_renders;
    while (t < w.second - 1e-9) {
      ThrowIfCancelled();
      // Adaptive step: at most event_max_step_px of image motion.
      const double probe = 1.0 / o.event_max_rate_hz;
      const double motion =
          ev_renderer.MaxPixelMotion(pose, flight.WorldFromCam0(t + probe)) / probe;
      double dt = motion > 0 ? o.event_max_step_px / motion : 1.0 / o.event_min_rate_hz;
      dt = std::clamp(dt, 1.0 / o.event_max_rate_hz, 1.0 / o.event_min_rate_hz);
      const double t_next = std::min(w.second, t + dt);
      pose = flight.WorldFromCam0(t_next);
      sensor.Step(ev_renderer.RenderLuminance(pose, t_next), t_next, &buffer);
      ++summary.event_renders;
      simulated += t_next - t;
      t = t_next;
      if (buffer.size() > (1u << 20)) {
        accumulate_preview(buffer);
        if (o.write_raw) all_events.insert(all_events.end(), buffer.begin(), buffer.end());
        writer.Append(buffer);
        summary.events += static_cast<int64_t>(buffer.size());
        buffer.clear();
      }
      const int64_t ms = static_cast<int64_t>(simulated * 1000);
      if (ms > done_ms) {
        progress.Step(ms - done_ms);
        done_ms = ms;
      }
    }
  }
  accumulate_preview(buffer);
  if (o.write_raw) all_events.insert(all_events.end(), buffer.begin(), buffer.end());
  writer.Append(buffer);
  summary.events += static_cast<int64_t>(buffer.size());
  writer.Close();
  if (o.write_raw) {
    RawWriterOptions ro;
    ro.geometry = EventGeometry{cam0.width, cam0.height};
    WriteEvt3(out_dir + "/events.raw", all_events, triggers, ro);
    LogInfo("simulate", Str() << "events.raw (EVT 3.0): " << all_events.size() << " events, "
                              << triggers.size() << " triggers");
  }
  if (preview_t >= 0) WriteEventCountPreview(count_on, count_off, out_dir, preview_t, preview_half);
  progress.Finish();
}

}  // namespace evortho::sim_internal
