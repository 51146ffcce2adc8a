// A full M3ED recording (Chaney et al., "M3ED: Multi-Robot, Multi-Sensor,
// Multi-Environment Event Dataset", CVPRW 2023), as written by
// daniilidis-group/m3ed build_system/bag_processing/rosbag2hdf5.py:
//   /prophesee/left/{x,y,t,p,ms_map_idx}   events (io/events_h5.h), LZF,
//                                          40,000-event chunks
//   /prophesee/left/calib/                 the event camera's calibration
//   /ovc/rgb/data    u8 [N, H, W, 3]       colour frames, LZF, one chunk per
//                                          frame (or /ovc/left/data [N,H,W,1])
//   /ovc/ts          i64 [N] us            frame times (shared by /ovc/*)
//   /ovc/ts_map_prophesee_left_t  u64 [N]  first event index per frame
//   /ovc/imu/{omega, accel} f64 [M, 3], /ovc/imu/ts i64 [M] us
//   /ovc/imu/calib/T_to_prophesee_left     4x4
//   <camera>/calib/{intrinsics [fx fy cx cy], distortion_model "radtan" |
//     "equidistant" | "none", distortion_coeffs [4], resolution [w h],
//     camera_model "pinhole", T_to_prophesee_left 4x4}
// and two optional groups M3ED itself does not write (EvMAPPER's rig has
// them): /ublox {ts us, fix [K, 3] = lat deg, lon deg, alt m, optional h_acc,
// v_acc [K] m or covariance [K, 9] m^2 (ENU, row-major)} and a range finder
// /sf000 or /range {ts us, range m}.
//
// Transform direction: T_to_prophesee_left is prophesee_left_from_cam
// (x_in_prophesee_left = T * x_in_cam). rosbag2hdf5.py insert_calibration()
// stores inv(T_cn_c0) accumulated from Kalibr's T_cn_cnm1 (cam_n from
// cam_{n-1}), and composes the IMU as pl_T_imu = pl_T_ol @ ol_T_imu; the
// M3ED authors confirm "transformations are wrt the prophesee left"
// (daniilidis-group/m3ed issue #7).
//
// Colour order: M3ED's frames are what cv_bridge's compressed_imgmsg_to_cv2
// (desired_encoding "passthrough", i.e. cv2.imdecode) returned: OpenCV BGR
// order, and hdf52media.py writes them to cv2.VideoWriter unconverted. The
// default here therefore takes the bytes as BGR; set
// M3edOptions::stored_color_order = kRgb for files written in RGB order.
//
// Times: microseconds in the file, seconds (t_us * 1e-6) in the API.
#pragma once

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "io/event_reader.h"
#include "io/gnss.h"
#include "io/kalibr.h"
#include "io/sensor_samples.h"

namespace evortho {

struct M3edOptions {
  // Event group (x, y, t, p, ms_map_idx, calib/). It is cam0 of the chain.
  std::string event_group = "/prophesee/left";
  // Frame groups tried in order; the first holding `data` is used.
  std::vector<std::string> frame_groups = {"/ovc/rgb", "/ovc/left"};
  // Channel order of 3-channel frames in the file (see the header comment).
  enum class ColorOrder { kBgr, kRgb };
  ColorOrder stored_color_order = ColorOrder::kBgr;

  bool Check(std::string* error) const;
};

// Opens the file once and reads metadata (shapes, frame times, ms maps are
// left to the event reader); frames, IMU, GNSS and range are read on demand.
// Throws evortho::Error(message, file, dataset) for missing datasets, wrong
// dtypes or shapes, unsorted times, frame count different from /ovc/ts, or
// unavailable compression filters. Not thread-safe.
class M3edRecording {
 public:
  explicit M3edRecording(const std::string& path, const M3edOptions& options = {});
  ~M3edRecording();
  M3edRecording(const M3edRecording&) = delete;
  M3edRecording& operator=(const M3edRecording&) = delete;

  const std::string& path() const;

  // The event stream of options.event_group (io/events_h5.h reader).
  std::unique_ptr<EventReader> OpenEvents() const;

  // Frames. frame_group() is "" when the file holds none (then num_frames()
  // is 0 and ReadFrame throws).
  const std::string& frame_group() const;
  size_t num_frames() const;
  int frame_width() const;
  int frame_height() const;
  int frame_channels() const;  // 1 or 3
  const std::vector<int64_t>& frame_times_us() const;
  double FrameTimeS(size_t i) const;
  std::vector<double> FrameTimesS() const;
  // Entry i = index of the first event with t >= frame time i
  // (/ovc/ts_map_<event group>_t); empty when the file has no map.
  const std::vector<uint64_t>& frame_event_index() const;
  // Frame i: CV_8UC3 in BGR order, or CV_8UC1. Reads that one frame (one
  // hyperslab, one chunk in M3ED), never the whole dataset.
  cv::Mat ReadFrame(size_t i);

  // IMU samples of /ovc/imu, time-sorted; empty when the group is absent.
  // Rows M3ED left unfilled (NaN values; ts = INT64_MIN, which is NaN cast
  // by h5py) are dropped with a warning.
  std::vector<ImuRateSample> ReadImu() const;

  // Camera chain: cam0 = the event camera, cam1 = the frame camera, with
  // cam1.cn_from_cnm1 = cam1_from_cam0 and cam_from_imu on both when
  // /ovc/imu/calib exists. Throws when a calibration dataset is missing.
  bool has_calibration() const;
  std::vector<KalibrCamera> CameraChain() const;

  // /ublox fixes (NaN rows dropped); empty when the group is absent (the
  // caller then needs --gnss).
  std::vector<GnssSample> ReadGnss() const;
  // /sf000 or /range; empty when absent.
  std::vector<RangeSample> ReadRange() const;

  // Every dataset with dtype, shape, chunking and filters, then what the
  // M3ED layout expects but the file lacks (for `evortho inspect`).
  std::string Describe() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

// True when an HDF5 file holds M3ED camera frames (/ovc/rgb/data or
// /ovc/left/data): a whole recording, not only an event stream. Opens the
// file's metadata only; false for unreadable files.
bool HasM3edFrames(const std::string& path);

}  // namespace evortho
