#include "events/reconstruction.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>

#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/logging.h"

namespace evortho {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr const char* kLearnedModelFile = "recon_unet.onnx";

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

// Recurrent network through cv::dnn. Buffered events are cut into steps of
// spec.step_s (else window_s), the last ending at the render time; each step
// becomes a voxel grid (padded to the model's multiple) and one recurrent step.
class OnnxReconstructor : public EventFrameReconstructor {
 public:
  OnnxReconstructor(const ReconstructionOptions& o, OnnxModelSpec spec, int w, int h)
      : options_(o), spec_(std::move(spec)), width_(w), height_(h) {
    const int m = std::max(1, spec_.pad_multiple);
    padded_w_ = (w + m - 1) / m * m;
    padded_h_ = (h + m - 1) / m * m;
    try {
      net_ = cv::dnn::readNetFromONNX(spec_.path);
    } catch (const cv::Exception& e) {
      throw Error(Str() << "cannot load ONNX model: " << e.what(), spec_.path);
    }
    if (net_.empty()) throw Error("cannot load ONNX model", spec_.path);
    net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    output_names_ = {"image"};
    for (const OnnxModelSpec::State& s : spec_.states) output_names_.push_back(s.output);
    Reset();
  }
  void Reset() override {
    pending_.clear();
    last_image_ = cv::Mat::zeros(height_, width_, CV_32F);
    states_.clear();
    for (const OnnxModelSpec::State& s : spec_.states) {
      const int shape[4] = {1, s.channels, padded_h_ / s.downscale, padded_w_ / s.downscale};
      states_.emplace_back(4, shape, CV_32F, cv::Scalar(0));
    }
    t_start_us_ = INT64_MIN;
  }
  void AddEvents(const Event* ev, size_t n) override {
    if (n == 0) return;
    if (t_start_us_ == INT64_MIN) t_start_us_ = ev[0].t_us;
    pending_.insert(pending_.end(), ev, ev + n);
  }
  cv::Mat Render(int64_t t_us) override {
    const double step_s = spec_.step_s > 0 ? spec_.step_s : options_.window_s;
    const int64_t win_us = std::max<int64_t>(1, static_cast<int64_t>(std::llround(step_s * 1e6)));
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
    // Normalised over the real sensor; padding cells stay empty (0).
    cv::Mat voxel = VoxelGrid(ev, n, t0, t1, spec_.voxel_bins, width_, height_);
    if (padded_w_ != width_ || padded_h_ != height_) voxel = PadVoxel(voxel);
    try {
      net_.setInput(voxel, "events");
      for (size_t s = 0; s < states_.size(); ++s) net_.setInput(states_[s], spec_.states[s].input);
      std::vector<cv::Mat> outs;
      net_.forward(outs, output_names_);
      const size_t pixels = static_cast<size_t>(padded_w_) * padded_h_;
      if (outs.empty() || outs[0].total() != pixels) {
        throw Error("ONNX model output 'image' is not 1 x 1 x H x W", spec_.path);
      }
      const cv::Mat image(padded_h_, padded_w_, CV_32F, outs[0].ptr<float>());
      last_image_ = image(cv::Rect(0, 0, width_, height_)).clone();
      for (size_t s = 0; s < states_.size(); ++s) {
        if (outs.size() <= s + 1 || outs[s + 1].total() != states_[s].total()) {
          throw Error(Str() << "ONNX model output '" << spec_.states[s].output
                            << "' does not match '" << spec_.states[s].input << "'",
                      spec_.path);
        }
        outs[s + 1].copyTo(states_[s]);
      }
    } catch (const cv::Exception& e) {
      throw Error(Str() << "ONNX inference failed: " << e.what(), spec_.path);
    }
  }
  cv::Mat PadVoxel(const cv::Mat& voxel) const {
    const int shape[4] = {1, spec_.voxel_bins, padded_h_, padded_w_};
    cv::Mat out(4, shape, CV_32F, cv::Scalar(0));
    for (int b = 0; b < spec_.voxel_bins; ++b) {
      const cv::Mat src(
          height_, width_, CV_32F,
          const_cast<float*>(voxel.ptr<float>()) + static_cast<size_t>(b) * width_ * height_);
      cv::Mat dst(padded_h_, padded_w_, CV_32F,
                  out.ptr<float>() + static_cast<size_t>(b) * padded_w_ * padded_h_);
      src.copyTo(dst(cv::Rect(0, 0, width_, height_)));
    }
    return out;
  }
  ReconstructionOptions options_;
  OnnxModelSpec spec_;
  int width_, height_, padded_w_ = 0, padded_h_ = 0;
  cv::dnn::Net net_;
  std::vector<cv::String> output_names_;
  std::vector<cv::Mat> states_;
  cv::Mat last_image_;
  std::vector<Event> pending_;
  int64_t t_start_us_ = INT64_MIN;
};

// Where the shipped model may live, in search order.
std::vector<std::string> LearnedModelCandidates() {
  std::vector<std::string> dirs;
  if (const char* env = std::getenv("EVORTHO_MODEL_DIR"); env && *env) dirs.push_back(env);
#ifdef EVORTHO_INSTALLED_MODEL_DIR
  dirs.push_back(EVORTHO_INSTALLED_MODEL_DIR);
#endif
#ifdef EVORTHO_SOURCE_MODEL_DIR
  dirs.push_back(EVORTHO_SOURCE_MODEL_DIR);
#endif
  return dirs;
}

}  // namespace

bool ReconstructionOptions::Check(std::string* error) const {
  if (method != "hpf" && method != "hpf2" && method != "count" && method != "cf" &&
      method != "learned" && method.rfind("onnx:", 0) != 0) {
    *error = "method must be hpf, hpf2, count, cf, learned or onnx:MODEL, got '" + method + "'";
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
  if (options.method == "learned")
    return std::make_unique<OnnxReconstructor>(options, LearnedModelSpec(), width, height);
  OnnxModelSpec spec;
  spec.path = options.method.substr(5);
  spec.voxel_bins = options.voxel_bins;
  if (options.onnx_state_channels > 0)
    spec.states.push_back({"state", "state_out", options.onnx_state_channels, 1});
  return std::make_unique<OnnxReconstructor>(options, spec, width, height);
}

OnnxModelSpec LearnedModelSpec() {
  // The layout scripts/train_recon.py exports (RecurrentUNet): 25 ms steps of
  // 5 bins, a 4-channel state at full and a 24-channel state at 1/4 size.
  OnnxModelSpec spec;
  spec.voxel_bins = 5;
  spec.step_s = 0.025;
  spec.pad_multiple = 4;
  spec.states = {{"state", "state_out", 4, 1}, {"state2", "state2_out", 24, 4}};
  std::string looked;
  for (const std::string& dir : LearnedModelCandidates()) {
    const std::string path = dir + "/" + kLearnedModelFile;
    if (std::ifstream(path).good()) {
      spec.path = path;
      return spec;
    }
    looked += (looked.empty() ? "" : ", ") + dir;
  }
  throw Error(Str() << "the learned reconstruction model " << kLearnedModelFile
                    << " is not installed (looked in: " << looked
                    << "); set EVORTHO_MODEL_DIR to the folder that holds it");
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
