// Event-frame reconstruction (issue 6, stage 4): an intensity-like image at a
// given time from the event stream, in the sensor (distorted) geometry.
//  - hpf: per-pixel high-pass filter of Scheerlinck, Barnes, Mahony,
//    "Continuous-time intensity estimation using event cameras", ACCV 2018:
//    L <- exp(-alpha*dt) * L + C*p, alpha = 2*pi*f_c, decayed to render time.
//  - hpf2: the same filter run forward over the past and backward over the
//    future of the frame, averaged (zero phase): a frame that does not
//    depend on the direction of motion (offline; reads history_s after it).
//  - cf: the complementary filter of the same paper, fusing log frames L_F:
//    L <- L_F + exp(-alpha*dt) * (L - L_F) + C*p, frames replace L_F.
//  - count: a per-pixel filter on the event *sequence* (time measured in
//    events, not seconds), in the style of B. Pfrommer's simple_image_recon:
//    a leaky integrator of polarity with the running polarity mean removed,
//    the cutoff given in events, and 3x3 smoothing of pixels gone quiet.
//  - onnx:MODEL: a recurrent E2VID/FireNet-style network through OpenCV
//    cv::dnn, fed a voxel grid (Rebecq et al., TPAMI 2019), its recurrent
//    state passed as extra inputs/outputs (see OnnxReconstructor).
//  - learned: the network trained here on the simulator and shipped with
//    evortho (models/recon_unet.onnx, scripts/train_recon.py), through the
//    same path with its own layout (LearnedModelSpec()).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "io/event_reader.h"

namespace evortho {

struct ReconstructionOptions {
  // "hpf", "hpf2", "count", "cf", "learned" or "onnx:<path to model.onnx>". hpf2 by
  // default: mapping is offline, and only hpf2 frames of adjacent survey
  // lines flown in opposite directions match (docs/events.md).
  std::string method = "hpf2";
  // Length of the event window that ends at each frame time (s). Stateless
  // methods (count) see only this window.
  double window_s = 0.005;
  // Extra span read before the window for stateful methods (hpf, cf, onnx):
  // their state starts from zero this long before the frame (s).
  double history_s = 0.25;
  // Log-intensity step of one event, C (dimensionless).
  double contrast_threshold = 0.2;
  // High-pass / complementary filter cutoff f_c (Hz); alpha = 2*pi*f_c.
  double cutoff_hz = 1.0;
  // count: filter time constant in events per pixel.
  double cutoff_events = 30.0;
  // count: pixels without an event in the last `quiet_s` are smoothed 3x3 (s).
  double quiet_s = 0.005;
  // onnx: temporal bins of the voxel grid.
  int voxel_bins = 5;
  // onnx: channels S of the recurrent state (0 = feed-forward model). The
  // model's inputs are named "events" (1 x bins x H x W) and, if S > 0,
  // "state" (1 x S x H x W); outputs "image" (1 x 1 x H x W) and, if S > 0,
  // "state_out" (1 x S x H x W).
  int onnx_state_channels = 0;
  // Percentiles of the robust contrast stretch to 8 bit (%).
  double percentile_low = 1.0;
  double percentile_high = 99.0;
  bool Check(std::string* error) const;

  bool IsStateful() const { return method != "count"; }
  bool IsNetwork() const { return method == "learned" || method.rfind("onnx:", 0) == 0; }
  bool NeedsFrames() const { return method == "cf"; }
  // Events after the frame (history_s of them) are needed too.
  bool NeedsFuture() const { return method == "hpf2"; }
};

class EventFrameReconstructor {
 public:
  virtual ~EventFrameReconstructor() = default;
  // Forgets all state (called before each frame's history span).
  virtual void Reset() = 0;
  // Events in time order, x < width and y < height.
  virtual void AddEvents(const Event* events, size_t n) = 0;
  // A log-intensity frame (CV_32F, sensor geometry) observed at t_us; only
  // the complementary filter uses it.
  virtual void AddLogFrame(int64_t t_us, const cv::Mat& log_frame) {}
  // The estimate at t_us (CV_32F, sensor geometry, log-intensity units for
  // hpf/cf, arbitrary for count/onnx), not normalised.
  virtual cv::Mat Render(int64_t t_us) = 0;
};

// How a recurrent ONNX model is fed. The model's inputs are "events" (1 x
// voxel_bins x H x W) and one input per state, its outputs "image" (1 x 1 x
// H x W) and one output per state; H and W are the sensor size padded with
// empty cells to a multiple of pad_multiple.
struct OnnxModelSpec {
  struct State {
    std::string input, output;
    int channels = 0;
    int downscale = 1;  // state size = padded size / downscale
  };
  std::string path;
  int voxel_bins = 5;
  // Events per recurrent step (s); 0 = ReconstructionOptions::window_s.
  double step_s = 0;
  int pad_multiple = 1;
  std::vector<State> states;
};

// The shipped model (`--method learned`): its file is found through
// $EVORTHO_MODEL_DIR, then the installed share/evortho/models, then the
// source tree's models/; throws evortho::Error naming the places looked at.
OnnxModelSpec LearnedModelSpec();

// Throws evortho::Error for an unknown method or an unreadable ONNX model.
std::unique_ptr<EventFrameReconstructor> MakeReconstructor(const ReconstructionOptions& options,
                                                           int width, int height);

// Robust contrast normalisation: maps the [low, high] percentiles of the
// finite values where mask != 0 (all pixels if mask is empty) to [0, 255].
cv::Mat NormalizeContrast(const cv::Mat& image_f32, double percentile_low, double percentile_high,
                          const cv::Mat& mask = {});

// Events per pixel (CV_32F) of a batch: the activity map used by fusion.
cv::Mat EventCountImage(const std::vector<Event>& events, int width, int height);

// The voxel grid of E2VID: `bins` time bins over [t0_us, t1_us], polarity
// +-1 spread bilinearly in time, then non-zero cells normalised to zero mean
// and unit standard deviation. Returns a 4-D blob 1 x bins x height x width.
cv::Mat VoxelGrid(const Event* events, size_t n, int64_t t0_us, int64_t t1_us, int bins, int width,
                  int height);

}  // namespace evortho
