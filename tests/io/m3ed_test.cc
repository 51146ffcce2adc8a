#include "io/m3ed.h"
#include "tests/io/event_testing.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/error.h"
#include "io/hdf5_lzf.h"
#include "tests/io/m3ed_writer.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::M3edCalibData;
using testing::M3edFileData;

std::vector<Event> MakeEvents(int n, int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> ux(0, width - 1), uy(0, height - 1), up(0, 1), dt(0, 6);
  std::vector<Event> events(n);
  int64_t t = 123;
  for (int i = 0; i < n; ++i) {
    t += dt(rng);  // many equal timestamps
    events[i] = {t, static_cast<uint16_t>(ux(rng)), static_cast<uint16_t>(uy(rng)),
                 static_cast<int8_t>(up(rng))};
  }
  return events;
}

// A random texture LZF can compress: random blocks of 4x4 pixels plus a
// little noise in one channel.
cv::Mat RandomTexture(int w, int h, int channels, uint32_t seed) {
  cv::RNG rng(seed);
  cv::Mat small((h + 3) / 4, (w + 3) / 4, CV_8UC(channels));
  rng.fill(small, cv::RNG::UNIFORM, 0, 256);
  cv::Mat big;
  cv::resize(small, big, cv::Size(), 4, 4, cv::INTER_NEAREST);
  cv::Mat out = big(cv::Rect(0, 0, w, h)).clone();
  for (int k = 0; k < w * h / 16; ++k)
    out.ptr<uint8_t>(rng.uniform(0, h))[rng.uniform(0, w) * channels] =
        static_cast<uint8_t>(rng.uniform(0, 256));
  return out;
}

Eigen::Matrix4d MakeTransform(const Eigen::Vector3d& axis, double angle, const Eigen::Vector3d& t) {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() = t;
  return m;
}

Camera MakeCamera(int w, int h, double f, DistortionModel model) {
  Camera c;
  c.width = w;
  c.height = h;
  c.fx = f;
  c.fy = f * 1.01;
  c.cx = w / 2.0 - 0.25;
  c.cy = h / 2.0 + 0.5;
  c.distortion = model;
  c.coeffs = {-0.11, 0.021, 0.0013, -0.0007};
  return c;
}

// A complete recording: 100,000 events (3 LZF chunks), 5 frames of 40x30,
// 400 Hz IMU, calibration, 5 Hz GNSS and a range finder.
M3edFileData MakeRecording() {
  M3edFileData d;
  d.events = MakeEvents(100'000, 64, 48, 11);
  const int64_t t_end = d.events.back().t_us;
  for (int i = 0; i < 5; ++i) {
    d.frames.push_back(RandomTexture(40, 30, 3, 100 + i));
    d.frame_ts_us.push_back(500 + i * (t_end / 5));
  }
  for (int j = 0; j * 2500 < t_end; ++j) {
    d.imu_ts_us.push_back(j * 2500);
    d.imu_omega.push_back({0.01 * j, -0.003 * j, std::sin(j * 0.1)});
    d.imu_accel.push_back({0.1, 9.81 - 0.001 * j, std::cos(j * 0.2)});
  }
  d.event_calib = M3edCalibData{MakeCamera(64, 48, 50, DistortionModel::kRadTan), "radtan",
                                Eigen::Matrix4d::Identity()};
  d.frame_calib =
      M3edCalibData{MakeCamera(40, 30, 35, DistortionModel::kEquidistant), "equidistant",
                    MakeTransform({0.2, 1, 0.1}, 0.3, {0.05, -0.02, 0.01})};
  d.imu_T_to_prophesee_left = MakeTransform({1, 0, 0.3}, -1.2, {0.1, 0.2, -0.3});
  for (int k = 0; k < 4; ++k) {
    d.gnss_ts_us.push_back(k * 200'000);
    d.gnss_fix.push_back({39.95 + 1e-5 * k, -75.19 - 2e-5 * k, 30 + 0.5 * k});
    d.gnss_h_acc.push_back(1.5 + k);
    d.gnss_v_acc.push_back(2.5 + k);
  }
  d.range_ts_us = {1000, 17'000, 33'000};
  d.range_m = {35.5, 35.75, 36.0};
  return d;
}

// Filter id and mask of the first chunk of a dataset, stored vs raw bytes.
struct ChunkFacts {
  bool has_lzf = false;
  uint32_t mask = 0;
  hsize_t stored = 0;
};
ChunkFacts FirstChunk(const std::string& path, const std::string& name) {
  ChunkFacts c;
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  hid_t dcpl = H5Dget_create_plist(d);
  unsigned flags = 0;
  size_t ncd = 0;
  c.has_lzf =
      H5Pget_filter_by_id2(dcpl, kLzfFilterId, &flags, &ncd, nullptr, 0, nullptr, nullptr) >= 0;
  hsize_t offset[4] = {0, 0, 0, 0};
  haddr_t addr = 0;
  H5Dget_chunk_info_by_coord(d, offset, &c.mask, &addr, &c.stored);
  H5Pclose(dcpl);
  H5Dclose(d);
  H5Fclose(f);
  return c;
}

TEST(M3ed, RoundTripAllStreams) {
  testing::TempDir dir;
  const std::string path = dir.Join("rec.h5");
  const M3edFileData d = MakeRecording();
  testing::WriteM3edFile(path, d);

  // LZF really compressed the event and frame chunks.
  for (const char* name : {"/prophesee/left/t", "/ovc/rgb/data"}) {
    const ChunkFacts c = FirstChunk(path, name);
    EXPECT_TRUE(c.has_lzf) << name;
    EXPECT_EQ(c.mask, 0u) << name;
  }
  EXPECT_LT(FirstChunk(path, "/prophesee/left/t").stored, 40'000u * 8);
  EXPECT_LT(FirstChunk(path, "/ovc/rgb/data").stored, 40u * 30 * 3);

  M3edRecording rec(path);
  // Events: geometry from calib/resolution (M3ED has no attributes), whole
  // stream and streamed windows, up to the last event (after the last entry
  // of M3ED's shorter ms_map_idx).
  auto events = rec.OpenEvents();
  EXPECT_EQ(events->Info().geometry.width, 64);
  EXPECT_EQ(events->Info().geometry.height, 48);
  EXPECT_EQ(events->Info().num_events, 100'000);
  std::vector<Event> all, streamed;
  events->ReadWindow(0, d.events.back().t_us + 1, &all);
  testing::ExpectSameEvents(all, d.events);
  for (int64_t t0 = 0; t0 <= d.events.back().t_us; t0 += 3'217)
    events->ReadWindow(t0, t0 + 3'217, &streamed);
  testing::ExpectSameEvents(streamed, d.events);
  std::vector<Event> tail;
  const int64_t last_ms = d.events.back().t_us / 1000 * 1000;
  events->ReadWindow(last_ms, last_ms + 1000, &tail);
  EXPECT_FALSE(tail.empty());
  EXPECT_EQ(tail.back().t_us, d.events.back().t_us);

  // Frames: exact bytes, BGR as stored, times in seconds, event index.
  EXPECT_EQ(rec.frame_group(), "/ovc/rgb");
  ASSERT_EQ(rec.num_frames(), 5u);
  EXPECT_EQ(rec.frame_width(), 40);
  EXPECT_EQ(rec.frame_height(), 30);
  EXPECT_EQ(rec.frame_channels(), 3);
  for (size_t i : {3u, 0u, 4u, 1u, 2u}) {  // random access
    const cv::Mat f = rec.ReadFrame(i);
    ASSERT_EQ(f.type(), CV_8UC3);
    EXPECT_EQ(cv::norm(f, d.frames[i], cv::NORM_INF), 0) << i;
    EXPECT_DOUBLE_EQ(rec.FrameTimeS(i), d.frame_ts_us[i] * 1e-6);
  }
  EXPECT_EQ(rec.FrameTimesS().size(), 5u);
  ASSERT_EQ(rec.frame_event_index().size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    const uint64_t k = rec.frame_event_index()[i];
    EXPECT_GE(d.events[k].t_us, d.frame_ts_us[i]);
    if (k > 0) {
      EXPECT_LT(d.events[k - 1].t_us, d.frame_ts_us[i]);
    }
  }
  // Stored RGB instead: the reader swaps to BGR.
  M3edOptions rgb;
  rgb.stored_color_order = M3edOptions::ColorOrder::kRgb;
  cv::Mat swapped;
  cv::cvtColor(d.frames[2], swapped, cv::COLOR_RGB2BGR);
  EXPECT_EQ(cv::norm(M3edRecording(path, rgb).ReadFrame(2), swapped, cv::NORM_INF), 0);

  // IMU.
  const auto imu = rec.ReadImu();
  ASSERT_EQ(imu.size(), d.imu_ts_us.size());
  for (size_t j = 0; j < imu.size(); ++j) {
    EXPECT_EQ(imu[j].t_s, d.imu_ts_us[j] * 1e-6);
    EXPECT_EQ(imu[j].omega_rad_s, d.imu_omega[j]);
    EXPECT_EQ(imu[j].accel_m_s2, d.imu_accel[j]);
  }

  // GNSS and range.
  const auto gnss = rec.ReadGnss();
  ASSERT_EQ(gnss.size(), 4u);
  for (size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(gnss[k].t_s, d.gnss_ts_us[k] * 1e-6);
    EXPECT_EQ(gnss[k].geodetic.lat_deg, d.gnss_fix[k].x());
    EXPECT_EQ(gnss[k].geodetic.lon_deg, d.gnss_fix[k].y());
    EXPECT_EQ(gnss[k].geodetic.alt_m, d.gnss_fix[k].z());
    EXPECT_EQ(gnss[k].h_acc_m, d.gnss_h_acc[k]);
    EXPECT_EQ(gnss[k].v_acc_m, d.gnss_v_acc[k]);
  }
  const auto range = rec.ReadRange();
  ASSERT_EQ(range.size(), 3u);
  EXPECT_EQ(range[2].t_s, 33000 * 1e-6);
  EXPECT_EQ(range[2].range_m, 36.0);

  const std::string text = rec.Describe();
  EXPECT_NE(text.find("/ovc/rgb/data  u8 [5, 30, 40, 3] chunks [1, 30, 40, 3] "
                      "lzf"),
            std::string::npos)
      << text;
  EXPECT_NE(text.find("/prophesee/left/t  i64 [100000] chunks [40000] lzf"), std::string::npos)
      << text;
  EXPECT_NE(text.find("missing: nothing"), std::string::npos) << text;
}

TEST(M3ed, CameraChainTransformDirection) {
  testing::TempDir dir;
  const std::string path = dir.Join("rec.h5");
  const M3edFileData d = MakeRecording();
  testing::WriteM3edFile(path, d);
  M3edRecording rec(path);
  ASSERT_TRUE(rec.has_calibration());
  const auto chain = rec.CameraChain();
  ASSERT_EQ(chain.size(), 2u);
  EXPECT_EQ(chain[0].name, "cam0");
  EXPECT_EQ(chain[0].rostopic, "/prophesee/left");
  EXPECT_EQ(chain[1].rostopic, "/ovc/rgb");
  const Camera& c0 = chain[0].camera;
  const Camera& e0 = d.event_calib->camera;
  EXPECT_EQ(c0.width, 64);
  EXPECT_EQ(c0.height, 48);
  EXPECT_EQ(c0.fx, e0.fx);
  EXPECT_EQ(c0.fy, e0.fy);
  EXPECT_EQ(c0.cx, e0.cx);
  EXPECT_EQ(c0.cy, e0.cy);
  EXPECT_EQ(c0.distortion, DistortionModel::kRadTan);
  EXPECT_EQ(c0.coeffs, e0.coeffs);
  EXPECT_EQ(chain[1].camera.distortion, DistortionModel::kEquidistant);
  EXPECT_EQ(chain[1].camera.width, 40);
  EXPECT_FALSE(chain[0].cn_from_cnm1.has_value());
  ASSERT_TRUE(chain[1].cn_from_cnm1.has_value());

  // T_to_prophesee_left maps a point from the camera into prophesee_left:
  // x_pl = R x_rgb + t, by hand, so cam1_from_cam0 must undo it.
  const Eigen::Matrix4d& T = d.frame_calib->T_to_prophesee_left;
  const Eigen::Vector3d x_rgb(0.3, -0.2, 4.0);
  Eigen::Vector3d x_pl;
  for (int r = 0; r < 3; ++r)
    x_pl[r] = T(r, 0) * x_rgb[0] + T(r, 1) * x_rgb[1] + T(r, 2) * x_rgb[2] + T(r, 3);
  EXPECT_LT((*chain[1].cn_from_cnm1 * x_pl - x_rgb).norm(), 1e-12);

  // The IMU: cam0_from_imu = T_imu (prophesee_left = cam0), cam1_from_imu
  // chains through prophesee_left.
  const Eigen::Matrix4d& Ti = *d.imu_T_to_prophesee_left;
  const Eigen::Vector3d x_imu(-1.0, 0.5, 2.0);
  const Eigen::Vector3d x_pl_imu = Ti.topLeftCorner<3, 3>() * x_imu + Ti.topRightCorner<3, 1>();
  ASSERT_TRUE(chain[0].cam_from_imu && chain[1].cam_from_imu);
  EXPECT_LT((*chain[0].cam_from_imu * x_imu - x_pl_imu).norm(), 1e-12);
  EXPECT_LT((*chain[1].cam_from_imu * x_imu - *chain[1].cn_from_cnm1 * x_pl_imu).norm(), 1e-12);
}

TEST(M3ed, MonoFramesAndAbsentOptionalGroups) {
  testing::TempDir dir;
  const std::string path = dir.Join("mono.h5");
  M3edFileData d;
  d.events = MakeEvents(1'000, 32, 24, 3);
  d.frame_group = "/ovc/left";
  for (int i = 0; i < 3; ++i) {
    d.frames.push_back(RandomTexture(16, 12, 1, 7 + i));
    d.frame_ts_us.push_back(100 + 1000 * i);
  }
  d.write_ts_map = false;
  testing::WriteM3edFile(path, d);
  M3edRecording rec(path);
  EXPECT_EQ(rec.frame_group(), "/ovc/left");
  ASSERT_EQ(rec.num_frames(), 3u);
  const cv::Mat f = rec.ReadFrame(1);
  ASSERT_EQ(f.type(), CV_8UC1);
  EXPECT_EQ(cv::norm(f, d.frames[1], cv::NORM_INF), 0);
  EXPECT_TRUE(rec.frame_event_index().empty());
  EXPECT_TRUE(rec.ReadImu().empty());
  EXPECT_TRUE(rec.ReadGnss().empty());
  EXPECT_TRUE(rec.ReadRange().empty());
  EXPECT_FALSE(rec.has_calibration());
  try {
    rec.CameraChain();
    ADD_FAILURE() << "no error without calibration";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "/prophesee/left/calib/intrinsics") << e.what();
  }
  const std::string text = rec.Describe();
  EXPECT_NE(text.find("/ublox/fix (GNSS (pass --gnss))"), std::string::npos) << text;
  EXPECT_NE(text.find("/ovc/imu/ts (IMU)"), std::string::npos) << text;
}

// Events of an h5py-written LZF file, recomputed from the generator's
// formulas (tests/data/events/make_m3ed_lzf_h5py.py).
TEST(M3ed, ReadsH5pyLzfFixture) {
  const std::string path = testing::TestDataDir() + "/events/m3ed_lzf_h5py.h5";
  M3edRecording rec(path);
  auto events = rec.OpenEvents();
  ASSERT_EQ(events->Info().num_events, 600);
  EXPECT_EQ(events->Info().geometry.width, 64);
  std::vector<Event> all, streamed;
  events->ReadWindow(0, 1'000'000, &all);
  ASSERT_EQ(all.size(), 600u);
  for (int64_t i = 0; i < 600; ++i) {
    ASSERT_EQ(all[i].x, (i * 37) % 64) << i;
    ASSERT_EQ(all[i].y, (i * 11) % 48) << i;
    ASSERT_EQ(all[i].t_us, 500 + i * 9 + (i / 100) * 1000) << i;
    ASSERT_EQ(all[i].p, (i * i + i / 3) % 2) << i;
  }
  for (int64_t t0 = 0; t0 < 12'000; t0 += 700) events->ReadWindow(t0, t0 + 700, &streamed);
  testing::ExpectSameEvents(streamed, all);

  ASSERT_EQ(rec.num_frames(), 2u);
  EXPECT_EQ(rec.frame_times_us(), (std::vector<int64_t>{2000, 42000}));
  for (int fr = 0; fr < 2; ++fr) {
    const cv::Mat f = rec.ReadFrame(fr);
    ASSERT_EQ(f.type(), CV_8UC3);
    ASSERT_EQ(f.cols, 8);
    ASSERT_EQ(f.rows, 6);
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 8; ++c)
        for (int ch = 0; ch < 3; ++ch)
          ASSERT_EQ(f.at<cv::Vec3b>(r, c)[ch], (fr * 100 + (r / 2) * 10 + ch * 50) % 256);
  }
  ASSERT_EQ(rec.frame_event_index().size(), 2u);
  EXPECT_EQ(rec.frame_event_index()[1], 600u);

  const auto imu = rec.ReadImu();
  ASSERT_EQ(imu.size(), 40u);
  for (int j = 0; j < 40; ++j) {
    EXPECT_EQ(imu[j].t_s, (1000 + 2500 * j) * 1e-6);
    EXPECT_EQ(imu[j].omega_rad_s, Eigen::Vector3d(0.001 * j, -0.002 * j, 0.25));
    EXPECT_EQ(imu[j].accel_m_s2, Eigen::Vector3d(0, 9.81, -0.5 * j));
  }

  const auto chain = rec.CameraChain();
  ASSERT_EQ(chain.size(), 2u);
  EXPECT_EQ(chain[0].camera.fx, 100.5);
  EXPECT_EQ(chain[0].camera.cy, 23.75);
  EXPECT_EQ(chain[0].camera.coeffs[1], 0.0625);
  EXPECT_EQ(chain[1].camera.distortion, DistortionModel::kEquidistant);
  EXPECT_EQ(chain[1].camera.width, 8);
  // T_to_prophesee_left of the RGB camera: x_pl = Rz(90) x_rgb + t, so
  // x_rgb = (1, 0, 0) lands at (0.05, 0.99, 0.002) in prophesee_left.
  const Eigen::Vector3d x_pl(0.05, 1 - 0.01, 0.002);
  EXPECT_LT((*chain[1].cn_from_cnm1 * x_pl - Eigen::Vector3d(1, 0, 0)).norm(), 1e-12);
  // IMU (1, 0, 0) lands at (1.1, 0.2, -0.3) in prophesee_left = cam0.
  EXPECT_LT(
      (*chain[0].cam_from_imu * Eigen::Vector3d(1, 0, 0) - Eigen::Vector3d(1.1, 0.2, -0.3)).norm(),
      1e-12);

  const auto gnss = rec.ReadGnss();
  ASSERT_EQ(gnss.size(), 2u);
  EXPECT_EQ(gnss[1].geodetic.lat_deg, 39.9501);
  EXPECT_EQ(gnss[1].geodetic.lon_deg, -75.1901);
  EXPECT_EQ(gnss[1].geodetic.alt_m, 20.75);
  EXPECT_EQ(gnss[1].h_acc_m, 1.25);
  EXPECT_EQ(gnss[1].v_acc_m, 2.25);
  EXPECT_EQ(gnss[1].t_s, 201000 * 1e-6);
  const auto range = rec.ReadRange();
  ASSERT_EQ(range.size(), 2u);
  EXPECT_EQ(range[1].range_m, 36.0);
}

// h5py (independent decoder) reads what evortho's LZF encoder wrote.
TEST(M3ed, H5pyReadsOurLzf) {
  std::string python = "/usr/bin/python3";
  if (testing::RunCommand(python + " -c 'import h5py'") != 0)
    GTEST_SKIP() << "python3 h5py not available";
  testing::TempDir dir;
  const std::string path = dir.Join("rec.h5");
  const M3edFileData d = MakeRecording();
  testing::WriteM3edFile(path, d);
  const std::string script = dir.Join("check.py");
  testing::WriteTextFile(script, R"(import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], 'r')
assert f['ovc/rgb/data'].compression == 'lzf'
assert f['prophesee/left/t'].compression == 'lzf'
print(int(f['prophesee/left/t'][:].sum()), int(f['prophesee/left/x'][:].sum()),
      int(f['ovc/rgb/data'][3].astype(np.int64).sum()))
)");
  std::string out;
  ASSERT_EQ(testing::RunCommand(python + " " + script + " " + path, &out), 0) << out;
  int64_t t_sum = 0, x_sum = 0;
  for (const Event& e : d.events) {
    t_sum += e.t_us;
    x_sum += e.x;
  }
  const int64_t frame_sum = static_cast<int64_t>(cv::sum(d.frames[3])[0] + cv::sum(d.frames[3])[1] +
                                                 cv::sum(d.frames[3])[2]);
  EXPECT_EQ(out, std::to_string(t_sum) + " " + std::to_string(x_sum) + " " +
                     std::to_string(frame_sum) + "\n");
}

// Rewrites dataset `name` of an existing file with new contents.
void ReplaceDataset(const std::string& path, const std::string& name, hid_t file_type,
                    hid_t mem_type, const std::vector<hsize_t>& dims, const void* data,
                    H5Z_filter_t filter = -1) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Ldelete(f, name.c_str(), H5P_DEFAULT);
  hid_t s = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  if (filter >= 0) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = 1;
    H5Pset_chunk(dcpl, static_cast<int>(chunk.size()), chunk.data());
    H5Pset_filter(dcpl, filter, H5Z_FLAG_OPTIONAL, 0, nullptr);
  }
  hid_t d = H5Dcreate2(f, name.c_str(), file_type, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  EXPECT_GE(d, 0) << name;
  H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
  H5Dclose(d);
  H5Pclose(dcpl);
  H5Sclose(s);
  H5Fclose(f);
}

void DeleteDataset(const std::string& path, const std::string& name) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  EXPECT_GE(H5Ldelete(f, name.c_str(), H5P_DEFAULT), 0);
  H5Fclose(f);
}

// Runs `fn`, expects an evortho::Error naming `dataset` whose text contains
// `words`.
template <typename Fn>
void ExpectError(Fn fn, const std::string& dataset, const std::string& words) {
  try {
    fn();
    ADD_FAILURE() << "no error for " << words;
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), dataset) << e.what();
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    EXPECT_FALSE(e.file().empty());
  }
}

TEST(M3ed, ErrorsNameFileAndDataset) {
  testing::TempDir dir;
  M3edFileData d = MakeRecording();
  d.events.resize(5'000);
  const std::string good = dir.Join("good.h5");
  testing::WriteM3edFile(good, d);
  auto fresh = [&](const std::string& name) {
    const std::string p = dir.Join(name);
    std::filesystem::copy_file(good, p);
    return p;
  };
  const std::vector<int64_t> ts4 = {1, 2, 3, 4};
  const std::vector<int64_t> ts_unsorted = {1, 2, 5, 4, 6};

  std::string p = fresh("no_ts.h5");
  DeleteDataset(p, "/ovc/ts");
  ExpectError([&] { M3edRecording r(p); }, "/ovc/ts", "missing dataset /ovc/ts");

  p = fresh("short_ts.h5");
  ReplaceDataset(p, "/ovc/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {4}, ts4.data());
  ExpectError([&] { M3edRecording r(p); }, "/ovc/ts",
              "frame count mismatch: /ovc/rgb/data has 5 frames but /ovc/ts "
              "has 4");

  p = fresh("unsorted_ts.h5");
  ReplaceDataset(p, "/ovc/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {5}, ts_unsorted.data());
  ExpectError([&] { M3edRecording r(p); }, "/ovc/ts", "not sorted at index 3");

  p = fresh("float_ts.h5");
  const double tsf[5] = {1, 2, 3, 4, 5};
  ReplaceDataset(p, "/ovc/ts", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {5}, tsf);
  ExpectError([&] { M3edRecording r(p); }, "/ovc/ts", "must hold integers");

  p = fresh("imu_rows.h5");
  const std::vector<double> omega(3 * 7, 0.5);
  ReplaceDataset(p, "/ovc/imu/omega", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {7, 3}, omega.data());
  ExpectError([&] { M3edRecording(p).ReadImu(); }, "/ovc/imu/omega",
              "has 7 rows but /ovc/imu/ts has");

  p = fresh("imu_shape.h5");
  ReplaceDataset(p, "/ovc/imu/omega", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {7}, omega.data());
  ExpectError([&] { M3edRecording(p).ReadImu(); }, "/ovc/imu/omega",
              "must have shape [M, 3], found [7]");

  // A frame dataset compressed with a filter this process lacks (Zstandard;
  // optional, so HDF5 records it without being able to run it).
  p = fresh("zstd.h5");
  std::vector<uint8_t> frames(5 * 30 * 40 * 3, 7);
  ReplaceDataset(p, "/ovc/rgb/data", H5T_STD_U8LE, H5T_NATIVE_UINT8, {5, 30, 40, 3}, frames.data(),
                 32015);
  if (H5Zfilter_avail(32015) <= 0)
    ExpectError([&] { M3edRecording r(p); }, "/ovc/rgb/data",
                "Zstandard filter (id 32015) which is not available here");

  p = fresh("u16_frames.h5");
  std::vector<uint16_t> frames16(5 * 30 * 40 * 3, 7);
  ReplaceDataset(p, "/ovc/rgb/data", H5T_STD_U16LE, H5T_NATIVE_UINT16, {5, 30, 40, 3},
                 frames16.data());
  ExpectError([&] { M3edRecording r(p); }, "/ovc/rgb/data",
              "must be u8 [N, H, W, 3] or [N, H, W, 1], found u16");

  p = fresh("bad_T.h5");
  const double not_rigid[16] = {2, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  ReplaceDataset(p, "/ovc/rgb/calib/T_to_prophesee_left", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {4, 4},
                 not_rigid);
  ExpectError([&] { M3edRecording(p).CameraChain(); }, "/ovc/rgb/calib/T_to_prophesee_left",
              "not a rigid 4x4");

  p = fresh("bad_model.h5");
  {
    hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    H5Ldelete(f, "/ovc/rgb/calib/distortion_model", H5P_DEFAULT);
    hid_t type = H5Tcopy(H5T_C_S1);
    H5Tset_size(type, 4);  // fixed-length string, as numpy bytes write it
    hid_t s = H5Screate(H5S_SCALAR);
    hid_t ds = H5Dcreate2(f, "/ovc/rgb/calib/distortion_model", type, s, H5P_DEFAULT, H5P_DEFAULT,
                          H5P_DEFAULT);
    H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, "fov ");
    H5Dclose(ds);
    H5Sclose(s);
    H5Tclose(type);
    H5Fclose(f);
  }
  ExpectError([&] { M3edRecording(p).CameraChain(); }, "/ovc/rgb/calib/distortion_model",
              "unknown distortion model 'fov'");

  // A corrupt LZF chunk fails the read of that frame only.
  p = fresh("corrupt.h5");
  {
    hid_t f = H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    hid_t ds = H5Dopen2(f, "/ovc/rgb/data", H5P_DEFAULT);
    const hsize_t offset[4] = {2, 0, 0, 0};
    const uint8_t junk[16] = {0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,
                              0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
    EXPECT_GE(H5Dwrite_chunk(ds, H5P_DEFAULT, 0, offset, sizeof(junk), junk), 0);
    H5Dclose(ds);
    H5Fclose(f);
  }
  M3edRecording corrupt(p);
  EXPECT_EQ(cv::norm(corrupt.ReadFrame(1), d.frames[1], cv::NORM_INF), 0);
  ExpectError([&] { corrupt.ReadFrame(2); }, "/ovc/rgb/data", "cannot read frame 2");
  ExpectError([&] { corrupt.ReadFrame(5); }, "/ovc/rgb/data", "out of range");
}

// A fuzzed recording whose frame chunks are declared larger than the frame
// (262147 channels of 3) made libhdf5's H5Dread run past its buffer (SEGV):
// the read is refused before H5Dread, naming the dataset.
TEST(M3ed, FrameChunkLargerThanTheFrameIsRefused) {
  const std::string path =
      testing::SourceDir() + "/tests/fuzz/regressions/events_h5/m3ed_readframe_segv";
  M3edRecording rec(path);
  ASSERT_GT(rec.num_frames(), 0u);
  ExpectError([&] { rec.ReadFrame(0); }, "/ovc/rgb/data",
              "chunk size 262147 in dimension 3 exceeds its fixed size 3 (corrupt file)");
}

// A variable-length string whose stored length is corrupt (the fuzz
// timeout: libhdf5 allocated and cleared the claimed 548 MB) is refused
// before libhdf5 reads it; the string as written still reads.
TEST(M3ed, VariableLengthStringClaimingTooManyBytesIsRefused) {
  testing::TempDir dir;
  M3edFileData d = MakeRecording();
  d.events.resize(5'000);
  const std::string path = dir.Join("vlen.h5");
  testing::WriteM3edFile(path, d);
  const std::string dataset = "/prophesee/left/calib/camera_model";
  haddr_t offset = HADDR_UNDEF;
  {
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    const hid_t ds = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
    offset = H5Dget_offset(ds);
    H5Dclose(ds);
    H5Fclose(f);
  }
  ASSERT_NE(offset, HADDR_UNDEF);
  EXPECT_NO_THROW(M3edRecording(path).CameraChain());
  {
    std::fstream io(path, std::ios::binary | std::ios::in | std::ios::out);
    io.seekp(static_cast<std::streamoff>(offset));
    const unsigned char length[4] = {0x01, 0xb0, 0xb3, 0x20};  // 548,646,913 bytes
    io.write(reinterpret_cast<const char*>(length), 4);
  }
  ExpectError([&] { M3edRecording(path).CameraChain(); }, dataset,
              "claims a string of 548646913 bytes (corrupt file?)");
  const std::string fuzz_input =
      testing::SourceDir() + "/tests/fuzz/regressions/events_h5/m3ed_vlen_string_timeout";
  ExpectError([&] { M3edRecording(fuzz_input).CameraChain(); }, dataset,
              "claims a string of 548646913 bytes (corrupt file?)");
}

// M3ED leaves IMU slots it could not fill as NaN (ts NaN cast to INT64_MIN).
TEST(M3ed, ImuRowsWithoutDataAreDropped) {
  testing::TempDir dir;
  const std::string path = dir.Join("nan.h5");
  M3edFileData d;
  d.events = MakeEvents(100, 8, 8, 1);
  d.imu_ts_us = {0, 2500, std::numeric_limits<int64_t>::min(), 7500};
  const double nan = std::numeric_limits<double>::quiet_NaN();
  d.imu_omega = {{1, 2, 3}, {nan, nan, nan}, {nan, nan, nan}, {4, 5, 6}};
  d.imu_accel = {{0, 0, 9.8}, {nan, nan, nan}, {nan, nan, nan}, {0, 0, 9.7}};
  testing::WriteM3edFile(path, d);
  const auto imu = M3edRecording(path).ReadImu();
  ASSERT_EQ(imu.size(), 2u);
  EXPECT_EQ(imu[1].t_s, 0.0075);
  EXPECT_EQ(imu[1].omega_rad_s, Eigen::Vector3d(4, 5, 6));
}

}  // namespace
}  // namespace evortho
