// Test-only writer of M3ED-layout HDF5 files (io/m3ed.h documents the
// layout), laid out as daniilidis-group/m3ed rosbag2hdf5.py writes them:
// LZF chunked datasets (events in 40,000-event chunks, frames one chunk per
// frame), uncompressed IMU omega/accel and ms_map_idx with
// floor(t_last / 1 ms) entries, calibration strings as variable-length UTF-8
// (h5py's Python str), no width/height attributes.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/camera.h"
#include "io/event_reader.h"

namespace evortho::testing {

struct M3edCalibData {
  Camera camera;
  std::string distortion_model = "radtan";  // written as given
  Eigen::Matrix4d T_to_prophesee_left = Eigen::Matrix4d::Identity();
};

struct M3edFileData {
  std::string event_group = "/prophesee/left";
  std::vector<Event> events;  // sorted by t
  int event_chunk = 40'000;
  // "/ovc/rgb" (CV_8UC3 frames) or "/ovc/left" (CV_8UC1); bytes stored as
  // given, [N, H, W, C].
  std::string frame_group = "/ovc/rgb";
  std::vector<cv::Mat> frames;
  std::vector<int64_t> frame_ts_us;
  bool write_ts_map = true;  // /ovc/ts_map_prophesee_left_t
  std::vector<int64_t> imu_ts_us;
  std::vector<Eigen::Vector3d> imu_omega, imu_accel;
  std::optional<M3edCalibData> event_calib, frame_calib;
  std::optional<Eigen::Matrix4d> imu_T_to_prophesee_left;
  std::vector<int64_t> gnss_ts_us;
  std::vector<Eigen::Vector3d> gnss_fix;       // lat deg, lon deg, alt m
  std::vector<double> gnss_h_acc, gnss_v_acc;  // optional (empty = absent)
  std::vector<int64_t> range_ts_us;
  std::vector<double> range_m;
};

// Writes `data` to `path` (overwrites). Aborts the test on HDF5 errors.
void WriteM3edFile(const std::string& path, const M3edFileData& data);

// The M3ED ms_map_idx of sorted times: entry k = first index with
// t >= k * 1000, for k < floor(t_last / 1000).
std::vector<uint64_t> M3edMsMap(const std::vector<int64_t>& t_us);

}  // namespace evortho::testing
