#include "events/reconstruction.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// exp(-x) for x >= 0 without a libm call (the per-event hot path): 2^f by a
// degree-5 polynomial and the exponent by bit assembly; relative error
// < 2e-7, and exactly 0 beyond x = 87.
inline float FastExpNeg(float x) {
  if (!(x < 87.f)) return 0.f;
  const float y = -x * 1.44269504f;     // log2(e)
  int32_t n = static_cast<int32_t>(y);  // truncates towards 0 (y <= 0)
  if (static_cast<float>(n) > y) --n;
  const float f = y - static_cast<float>(n);  // [0, 1)
  const float p =
      1.f + f * (0.693147182f +
                 f * (0.240226337f + f * (0.0555036f + f * (0.00961355f + f * 0.00133335f))));
  const int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
}

// Per-pixel time stamps are 32-bit microseconds relative to a base, packed
// with the state so that one event touches one cache line (random pixel
// access over a 1280x720 sensor is memory bound otherwise).
struct PixelTime {
  int64_t base_us = 0;
  // Offset of t from the base; rebases all pixels when it would overflow.
  template <typename Pixels>
  int32_t Offset(int64_t t_us, Pixels& pixels) {
    int64_t d = t_us - base_us;
    if (d > INT32_MAX || d < INT32_MIN) {
      const int64_t new_base = t_us;
      for (auto& px : pixels) {
        const int64_t abs_t = base_us + px.t;
        px.t = static_cast<int32_t>(std::clamp<int64_t>(abs_t - new_base, INT32_MIN, INT32_MAX));
      }
      base_us = new_base;
      d = 0;
    }
    return static_cast<int32_t>(d);
  }
};

// Scheerlinck et al. 2018, eq. (7): per-pixel first-order high-pass filter.
class HpfReconstructor : public EventFrameReconstructor {
 public:
  HpfReconstructor(const ReconstructionOptions& o, int w, int h)
      : width_(w),
        height_(h),
        alpha_per_us_(static_cast<float>(kTwoPi * o.cutoff_hz * 1e-6)),
        c_(static_cast<float>(o.contrast_threshold)) {
    Reset();
  }
  void Reset() override {
    px_.assign(static_cast<size_t>(width_) * height_, Pixel{});
    time_ = PixelTime();
    first_ = true;
  }
  void AddEvents(const Event* ev, size_t n) override {
    if (n == 0) return;
    if (first_) {
      time_.base_us = ev[0].t_us;
      for (Pixel& p : px_) p.t = 0;
      first_ = false;
    }
    const float a = alpha_per_us_, c = c_;
    for (size_t i = 0; i < n; ++i) {
      const Event& e = ev[i];
      const int32_t t = time_.Offset(e.t_us, px_);
      Pixel& p = px_[static_cast<size_t>(e.y) * width_ + e.x];
      const float dt = static_cast<float>(t - p.t);
      p.log = p.log * FastExpNeg(a * dt) + (e.p ? c : -c);
      p.t = t;
    }
  }
  cv::Mat Render(int64_t t_us) override {
    cv::Mat out(height_, width_, CV_32F);
    float* o = out.ptr<float>();
    for (size_t i = 0; i < px_.size(); ++i) {
      const float dt = static_cast<float>(std::max<int64_t>(0, t_us - (time_.base_us + px_[i].t)));
      o[i] = px_[i].log * std::exp(-alpha_per_us_ * dt);
    }
    return out;
  }

 private:
  struct Pixel {
    float log = 0;
    int32_t t = 0;
  };
  int width_, height_;
  float alpha_per_us_, c_;
  std::vector<Pixel> px_;
  PixelTime time_;
  bool first_ = true;
};

// Zero-phase high-pass: the hpf run forward over the events before t and
// backward (time reversed, polarity negated) over the events after t, then
// averaged. The forward filter leaves log I minus an exponential average of
// the past, i.e. a trail behind the motion: frames of one scene flown in
// opposite directions come out with opposite relief and do not match. The
// two-sided average subtracts a symmetric average instead, so the frame no
// longer depends on the direction of motion (offline only: it needs events
// after the frame).
class ZeroPhaseHpfReconstructor : public EventFrameReconstructor {
 public:
  ZeroPhaseHpfReconstructor(const ReconstructionOptions& o, int w, int h)
      : forward_(o, w, h), backward_(o, w, h) {}
  void Reset() override {
    events_.clear();
    forward_.Reset();
    backward_.Reset();
  }
  void AddEvents(const Event* ev, size_t n) override { events_.insert(events_.end(), ev, ev + n); }
  cv::Mat Render(int64_t t_us) override {
    const auto split = std::upper_bound(events_.begin(), events_.end(), t_us,
                                        [](int64_t t, const Event& e) { return t < e.t_us; });
    forward_.Reset();
    forward_.AddEvents(events_.data(), static_cast<size_t>(split - events_.begin()));
    std::vector<Event> reversed(events_.rbegin(), std::make_reverse_iterator(split));
    for (Event& e : reversed) {
      e.t_us = -e.t_us;
      e.p = e.p ? 0 : 1;
    }
    backward_.Reset();
    backward_.AddEvents(reversed.data(), reversed.size());
    cv::Mat out = forward_.Render(t_us) + backward_.Render(-t_us);
    return 0.5 * out;
  }

 private:
  std::vector<Event> events_;
  HpfReconstructor forward_, backward_;
};

// Scheerlinck et al. 2018, eq. (12): complementary filter with log frames.
class CfReconstructor : public EventFrameReconstructor {
 public:
  CfReconstructor(const ReconstructionOptions& o, int w, int h)
      : width_(w),
        height_(h),
        alpha_per_us_(static_cast<float>(kTwoPi * o.cutoff_hz * 1e-6)),
        c_(static_cast<float>(o.contrast_threshold)) {
    Reset();
  }
  void Reset() override {
    px_.assign(static_cast<size_t>(width_) * height_, Pixel{});
    time_ = PixelTime();
    has_time_ = false;
    has_frame_ = false;
  }
  void AddEvents(const Event* ev, size_t n) override {
    if (n == 0) return;
    StartClock(ev[0].t_us);
    const float a = alpha_per_us_, c = c_;
    for (size_t i = 0; i < n; ++i) {
      const Event& e = ev[i];
      const int32_t t = time_.Offset(e.t_us, px_);
      Pixel& p = px_[static_cast<size_t>(e.y) * width_ + e.x];
      const float dt = static_cast<float>(t - p.t);
      p.log = p.frame + FastExpNeg(a * dt) * (p.log - p.frame) + (e.p ? c : -c);
      p.t = t;
    }
  }
  void AddLogFrame(int64_t t_us, const cv::Mat& log_frame) override {
    if (log_frame.rows != height_ || log_frame.cols != width_ || log_frame.type() != CV_32F) {
      throw Error("complementary filter: log frame has the wrong size or type");
    }
    StartClock(t_us);
    const cv::Mat cont = log_frame.isContinuous() ? log_frame : log_frame.clone();
    const float* nf = cont.ptr<float>();
    const int32_t t = time_.Offset(t_us, px_);
    for (size_t i = 0; i < px_.size(); ++i) {
      Pixel& p = px_[i];
      if (!has_frame_) {
        p.log = nf[i];  // start from the first frame (its steady state)
      } else {
        const float dt = static_cast<float>(std::max(0, t - p.t));
        p.log = p.frame + std::exp(-alpha_per_us_ * dt) * (p.log - p.frame);
      }
      p.frame = nf[i];
      p.t = t;
    }
    has_frame_ = true;
  }
  cv::Mat Render(int64_t t_us) override {
    cv::Mat out(height_, width_, CV_32F);
    float* o = out.ptr<float>();
    for (size_t i = 0; i < px_.size(); ++i) {
      const Pixel& p = px_[i];
      const float dt = static_cast<float>(std::max<int64_t>(0, t_us - (time_.base_us + p.t)));
      o[i] = p.frame + std::exp(-alpha_per_us_ * dt) * (p.log - p.frame);
    }
    return out;
  }

 private:
  struct Pixel {
    float log = 0;
    float frame = 0;
    int32_t t = 0;
  };
  void StartClock(int64_t t_us) {
    if (has_time_) return;
    time_.base_us = t_us;
    for (Pixel& p : px_) p.t = 0;
    has_time_ = true;
  }
  int width_, height_;
  float alpha_per_us_, c_;
  std::vector<Pixel> px_;
  PixelTime time_;
  bool has_time_ = false;
  bool has_frame_ = false;
};

// Event-count filter: time measured in events at each pixel. With lambda =
// exp(-1/N_c): pbar <- lambda*pbar + (1-lambda)*p; L <- lambda*L + C*(p - pbar).
// Two states per pixel (a second-order filter); removing the running mean of
// polarity cancels the drift from unequal ON/OFF thresholds.
class CountReconstructor : public EventFrameReconstructor {
 public:
  CountReconstructor(const ReconstructionOptions& o, int w, int h)
      : width_(w),
        height_(h),
        lambda_(static_cast<float>(std::exp(-1.0 / o.cutoff_events))),
        c_(static_cast<float>(o.contrast_threshold)),
        quiet_us_(static_cast<int64_t>(o.quiet_s * 1e6)) {
    Reset();
  }
  void Reset() override {
    const size_t n = static_cast<size_t>(width_) * height_;
    log_.assign(n, 0.f);
    pbar_.assign(n, 0.f);
    t_last_us_.assign(n, INT64_MIN / 2);
  }
  void AddEvents(const Event* ev, size_t n) override {
    float* log = log_.data();
    float* pbar = pbar_.data();
    int64_t* t_last = t_last_us_.data();
    const float lam = lambda_, c = c_;
    for (size_t i = 0; i < n; ++i) {
      const Event& e = ev[i];
      const size_t idx = static_cast<size_t>(e.y) * width_ + e.x;
      const float p = e.p ? 1.f : -1.f;
      pbar[idx] = lam * pbar[idx] + (1.f - lam) * p;
      log[idx] = lam * log[idx] + c * (p - pbar[idx]);
      t_last[idx] = e.t_us;
    }
  }
  cv::Mat Render(int64_t t_us) override {
    cv::Mat state(height_, width_, CV_32F, log_.data());
    cv::Mat smooth;
    cv::GaussianBlur(state, smooth, cv::Size(3, 3), 0, 0, cv::BORDER_REPLICATE);
    cv::Mat out(height_, width_, CV_32F);
    float* o = out.ptr<float>();
    const float* s = smooth.ptr<float>();
    for (size_t i = 0; i < log_.size(); ++i) {
      o[i] = (t_us - t_last_us_[i] > quiet_us_) ? s[i] : log_[i];
    }
    return out;
  }

 private:
  int width_, height_;
  float lambda_, c_;
  int64_t quiet_us_;
  std::vector<float> log_, pbar_;
  std::vector<int64_t> t_last_us_;
};

// Recurrent network through cv::dnn. Buffered events are cut into windows of
// `window_s`; each window becomes a voxel grid and one recurrent step.
class OnnxReconstructor : public EventFrameReconstructor {
 public:
  OnnxReconstructor(const ReconstructionOptions& o, const std::string& path, int w, int h)
      : options_(o), path_(path), width_(w), height_(h) {
    try {
      net_ = cv::dnn::readNetFromONNX(path);
    } catch (const cv::Exception& e) {
      throw Error(Str() << "cannot load ONNX model: " << e.what(), path);
    }
    if (net_.empty()) throw Error("cannot load ONNX model", path);
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    Reset();
  }
  void Reset() override {
    pending_.clear();
    last_image_ = cv::Mat::zeros(height_, width_, CV_32F);
    if (options_.onnx_state_channels > 0) {
      const int shape[4] = {1, options_.onnx_state_channels, height_, width_};
      state_ = cv::Mat(4, shape, CV_32F, cv::Scalar(0));
    }
    t_start_us_ = INT64_MIN;
  }
  void AddEvents(const Event* ev, size_t n) override {
    if (n == 0) return;
    if (t_start_us_ == INT64_MIN) t_start_us_ = ev[0].t_us;
    pending_.insert(pending_.end(), ev, ev + n);
  }
  cv::Mat Render(int64_t t_us) override {
    const int64_t win_us = std::max<int64_t>(1, static_cast<int64_t>(options_.window_s * 1e6));
    if (t_start_us_ == INT64_MIN) t_start_us_ = t_us - win_us;
    // Steps over [t_start, t_us] in windows of win_us, the last ending at t_us.
    const int64_t span = t_us - t_start_us_;
    const int64_t steps = std::max<int64_t>(1, (span + win_us - 1) / win_us);
    size_t begin = 0;
    for (int64_t k = 0; k < steps; ++k) {
      const int64_t t1 = t_us - (steps - 1 - k) * win_us;
      const int64_t t0 = t1 - win_us;
      while (begin < pending_.size() && pending_[begin].t_us < t0) ++begin;
      size_t end = begin;
      while (end < pending_.size() && pending_[end].t_us < t1) ++end;
      Step(pending_.data() + begin, end - begin, t0, t1);
      begin = end;
    }
    pending_.clear();
    t_start_us_ = t_us;
    return last_image_.clone();
  }

 private:
  void Step(const Event* ev, size_t n, int64_t t0, int64_t t1) {
    cv::Mat voxel = VoxelGrid(ev, n, t0, t1, options_.voxel_bins, width_, height_);
    try {
      net_.setInput(voxel, "events");
      std::vector<cv::String> names = {"image"};
      if (options_.onnx_state_channels > 0) {
        net_.setInput(state_, "state");
        names.push_back("state_out");
      }
      std::vector<cv::Mat> outs;
      net_.forward(outs, names);
      if (outs.empty() || outs[0].total() != static_cast<size_t>(width_) * height_) {
        throw Error("ONNX model output 'image' is not 1 x 1 x H x W", path_);
      }
      last_image_ = cv::Mat(height_, width_, CV_32F, outs[0].ptr<float>()).clone();
      if (options_.onnx_state_channels > 0) {
        if (outs.size() < 2 || outs[1].total() != state_.total()) {
          throw Error("ONNX model output 'state_out' does not match 'state'", path_);
        }
        outs[1].copyTo(state_);
      }
    } catch (const cv::Exception& e) {
      throw Error(Str() << "ONNX inference failed: " << e.what(), path_);
    }
  }
  ReconstructionOptions options_;
  std::string path_;
  int width_, height_;
  cv::dnn::Net net_;
  cv::Mat state_, last_image_;
  std::vector<Event> pending_;
  int64_t t_start_us_ = INT64_MIN;
};

}  // namespace

bool ReconstructionOptions::Check(std::string* error) const {
  if (method != "hpf" && method != "hpf2" && method != "count" && method != "cf" &&
      method.rfind("onnx:", 0) != 0) {
    *error = "method must be hpf, hpf2, count, cf or onnx:MODEL, got '" + method + "'";
    return false;
  }
  if (method.rfind("onnx:", 0) == 0 && method.size() <= 5) {
    *error = "onnx: needs a model path (onnx:/path/model.onnx)";
    return false;
  }
  if (!(window_s > 0) || !(history_s >= 0) || !(contrast_threshold > 0) || !(cutoff_hz >= 0) ||
      !(cutoff_events > 0) || !(quiet_s >= 0)) {
    *error =
        "window_s, contrast_threshold, cutoff_events must be > 0; history_s, "
        "cutoff_hz, quiet_s >= 0";
    return false;
  }
  if (voxel_bins < 1 || onnx_state_channels < 0) {
    *error = "voxel_bins must be >= 1 and onnx_state_channels >= 0";
    return false;
  }
  if (!(percentile_low >= 0 && percentile_low < percentile_high && percentile_high <= 100)) {
    *error = "need 0 <= percentile_low < percentile_high <= 100";
    return false;
  }
  return true;
}

std::unique_ptr<EventFrameReconstructor> MakeReconstructor(const ReconstructionOptions& options,
                                                           int width, int height) {
  std::string error;
  if (!options.Check(&error)) throw Error("reconstruction options: " + error);
  if (width <= 0 || height <= 0) throw Error("reconstruction: empty sensor geometry");
  if (options.method == "hpf") return std::make_unique<HpfReconstructor>(options, width, height);
  if (options.method == "hpf2")
    return std::make_unique<ZeroPhaseHpfReconstructor>(options, width, height);
  if (options.method == "cf") return std::make_unique<CfReconstructor>(options, width, height);
  if (options.method == "count")
    return std::make_unique<CountReconstructor>(options, width, height);
  return std::make_unique<OnnxReconstructor>(options, options.method.substr(5), width, height);
}

cv::Mat NormalizeContrast(const cv::Mat& image_f32, double percentile_low, double percentile_high,
                          const cv::Mat& mask) {
  EVORTHO_CHECK(image_f32.type() == CV_32F);
  std::vector<float> values;
  values.reserve(image_f32.total());
  for (int y = 0; y < image_f32.rows; ++y) {
    const float* row = image_f32.ptr<float>(y);
    const uint8_t* m = mask.empty() ? nullptr : mask.ptr<uint8_t>(y);
    for (int x = 0; x < image_f32.cols; ++x) {
      if ((m == nullptr || m[x]) && std::isfinite(row[x])) values.push_back(row[x]);
    }
  }
  cv::Mat out(image_f32.size(), CV_8U, cv::Scalar(0));
  if (values.empty()) return out;
  auto pick = [&](double pct) {
    const size_t k =
        std::min(values.size() - 1, static_cast<size_t>(pct / 100.0 * (values.size() - 1) + 0.5));
    std::nth_element(values.begin(), values.begin() + k, values.end());
    return values[k];
  };
  const float lo = pick(percentile_low);
  const float hi = pick(percentile_high);
  const float scale = hi > lo ? 255.f / (hi - lo) : 0.f;
  for (int y = 0; y < image_f32.rows; ++y) {
    const float* row = image_f32.ptr<float>(y);
    uint8_t* o = out.ptr<uint8_t>(y);
    for (int x = 0; x < image_f32.cols; ++x) {
      const float v = std::isfinite(row[x]) ? (hi > lo ? (row[x] - lo) * scale : 127.5f) : 0.f;
      o[x] = cv::saturate_cast<uint8_t>(v);
    }
  }
  return out;
}

cv::Mat EventCountImage(const std::vector<Event>& events, int width, int height) {
  cv::Mat count(height, width, CV_32F, cv::Scalar(0));
  float* c = count.ptr<float>();
  for (const Event& e : events) {
    if (e.x < width && e.y < height) c[static_cast<size_t>(e.y) * width + e.x] += 1.f;
  }
  return count;
}

cv::Mat VoxelGrid(const Event* events, size_t n, int64_t t0_us, int64_t t1_us, int bins, int width,
                  int height) {
  const int shape[4] = {1, bins, height, width};
  cv::Mat voxel(4, shape, CV_32F, cv::Scalar(0));
  float* v = voxel.ptr<float>();
  const size_t plane = static_cast<size_t>(width) * height;
  const double span = static_cast<double>(std::max<int64_t>(1, t1_us - t0_us));
  for (size_t i = 0; i < n; ++i) {
    const Event& e = events[i];
    if (e.x >= width || e.y >= height) continue;
    const double tn = (bins - 1) * (e.t_us - t0_us) / span;
    const int b0 = std::clamp(static_cast<int>(std::floor(tn)), 0, bins - 1);
    const float w1 = static_cast<float>(std::clamp(tn - b0, 0.0, 1.0));
    const float p = e.p ? 1.f : -1.f;
    const size_t idx = static_cast<size_t>(e.y) * width + e.x;
    v[b0 * plane + idx] += p * (1.f - w1);
    if (b0 + 1 < bins) v[(b0 + 1) * plane + idx] += p * w1;
  }
  // Normalise the non-zero cells (E2VID).
  double sum = 0, sum2 = 0;
  size_t nz = 0;
  const size_t total = plane * bins;
  for (size_t i = 0; i < total; ++i) {
    if (v[i] != 0.f) {
      sum += v[i];
      sum2 += static_cast<double>(v[i]) * v[i];
      ++nz;
    }
  }
  if (nz > 1) {
    const double mean = sum / nz;
    const double sd = std::sqrt(std::max(1e-12, sum2 / nz - mean * mean));
    for (size_t i = 0; i < total; ++i) {
      if (v[i] != 0.f) v[i] = static_cast<float>((v[i] - mean) / sd);
    }
  }
  return voxel;
}

}  // namespace evortho
