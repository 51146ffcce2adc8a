// `Simulate` end to end on the tiny preset: every file of the sequence
// contract exists, parses and agrees with the summary; the HDF5 layout and
// ms_map_idx invariant are checked with the HDF5 C API directly.
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <hdf5.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/geodesy.h"
#include "io/csv.h"
#include "io/events_h5.h"
#include "io/geotiff.h"
#include "io/kalibr.h"
#include "sim/simulator.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

namespace fs = std::filesystem;

std::vector<std::vector<std::string>> ReadCsvRows(const std::string& path, std::string* header) {
  std::ifstream in(path);
  std::string line;
  std::vector<std::vector<std::string>> rows;
  std::getline(in, *header);
  while (std::getline(in, line)) {
    std::vector<std::string> cols;
    size_t start = 0;
    while (true) {
      const size_t c = line.find(',', start);
      cols.push_back(line.substr(start, c - start));
      if (c == std::string::npos) break;
      start = c + 1;
    }
    rows.push_back(cols);
  }
  return rows;
}

// Reads a 1-D dataset and checks its HDF5 type class / size / sign.
template <typename T>
std::vector<T> ReadDataset(hid_t file, const char* name, H5T_class_t cls, size_t size,
                           H5T_sign_t sign, hid_t mem_type) {
  const hid_t ds = H5Dopen2(file, name, H5P_DEFAULT);
  EXPECT_GE(ds, 0) << name;
  if (ds < 0) return {};
  const hid_t type = H5Dget_type(ds);
  EXPECT_EQ(H5Tget_class(type), cls) << name;
  EXPECT_EQ(H5Tget_size(type), size) << name;
  if (cls == H5T_INTEGER) EXPECT_EQ(H5Tget_sign(type), sign) << name;
  const hid_t space = H5Dget_space(ds);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(space, &n, nullptr);
  std::vector<T> v(n);
  if (n > 0) EXPECT_GE(H5Dread(ds, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
  H5Sclose(space);
  H5Tclose(type);
  H5Dclose(ds);
  return v;
}

TEST(SimEndToEnd, TinyPresetWritesTheSequenceContract) {
  testing::TempDir dir("sim_e2e");
  const std::string seq = dir.Join("seq");
  SimulatorOptions o;
  ApplySimulatorPreset("tiny", &o);
  o.seed = 3;
  o.write_raw = true;
  const SimulateSummary s = Simulate(o, seq);
  EXPECT_GT(s.rgb_frames, 10);
  EXPECT_GT(s.events, 1000);

  for (const char* f :
       {"events.h5", "rgb/frames.csv", "imu.csv", "gnss.csv", "range.csv", "calib.yaml",
        "sync/events.csv", "sync/rgb.csv", "sync/imu.csv", "truth/world.tif", "truth/poses.csv",
        "truth/clocks.yaml", "truth/meta.json", "truth/cam0/frames.csv"}) {
    EXPECT_TRUE(fs::exists(seq + "/" + f)) << f;
  }
  // Frames: one PNG per row, RGB size, t increasing.
  std::string header;
  const auto frames = ReadCsvRows(seq + "/rgb/frames.csv", &header);
  EXPECT_EQ(header, "file,t");
  ASSERT_EQ(static_cast<int>(frames.size()), s.rgb_frames);
  double last_t = -1;
  for (const auto& r : frames) {
    ASSERT_EQ(r.size(), 2u);
    const cv::Mat img = cv::imread(seq + "/rgb/" + r[0], cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty()) << r[0];
    EXPECT_EQ(img.cols, 200);
    EXPECT_EQ(img.rows, 150);
    EXPECT_EQ(img.type(), CV_8UC3);
    const double t = std::stod(r[1]);
    EXPECT_GT(t, last_t);
    last_t = t;
  }
  // Poses: both sensors at every frame time.
  const auto poses = ReadCsvRows(seq + "/truth/poses.csv", &header);
  EXPECT_EQ(header, "sensor,t,easting,northing,up,qw,qx,qy,qz");
  EXPECT_EQ(static_cast<int>(poses.size()), 2 * s.rgb_frames);
  // Calibration round trip through the Kalibr reader.
  const auto cams = ReadKalibrCamchain(seq + "/calib.yaml");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[0].camera.width, 160);
  EXPECT_EQ(cams[1].camera.width, 200);
  ASSERT_TRUE(cams[1].cn_from_cnm1.has_value());
  const Rigid3d expected = SimCam1FromCam0(o);
  EXPECT_LT((cams[1].cn_from_cnm1->translation - expected.translation).norm(), 1e-9);
  EXPECT_NEAR(RotationAngleDeg(cams[1].cn_from_cnm1->rotation, expected.rotation), 0, 1e-6);
  EXPECT_GT(RotationAngleDeg(expected.rotation, Eigen::Quaterniond::Identity()), 0.5);
  // IMU at 400 Hz; at rest in level flight the specific force is ~ +g along
  // -z of the nadir camera (z points down, up = -z).
  const auto imu = ReadCsvRows(seq + "/imu.csv", &header);
  EXPECT_EQ(header, "t,wx,wy,wz,ax,ay,az");
  ASSERT_GT(imu.size(), 100u);
  EXPECT_NEAR(std::stod(imu[1][0]) - std::stod(imu[0][0]), 1.0 / 400, 1e-6);
  double az = 0;
  for (const auto& r : imu) az += std::stod(r[6]);
  EXPECT_NEAR(az / imu.size(), -9.80665, 0.3);
  // GNSS near the site in lat/lon.
  const auto gnss = ReadCsvRows(seq + "/gnss.csv", &header);
  EXPECT_EQ(header, "t,lat,lon,alt,h_acc,v_acc");
  ASSERT_GT(gnss.size(), 5u);
  EXPECT_NEAR(std::stod(gnss[0][1]), o.lat_deg, 0.01);
  EXPECT_NEAR(std::stod(gnss[0][2]), o.lon_deg, 0.01);
  EXPECT_NEAR(std::stod(gnss[0][3]), o.ground_height_m + o.flight.altitude_m, 0.5);
  // Range ~ altitude.
  const auto range = ReadCsvRows(seq + "/range.csv", &header);
  EXPECT_EQ(header, "t,range_m");
  EXPECT_NEAR(std::stod(range[range.size() / 2][1]), o.flight.altitude_m, 0.5);

  // world.tif: georeferenced in the site's UTM zone, covering the poses.
  const RasterInfo info = ReadRasterInfo(seq + "/truth/world.tif");
  const UtmZone zone = UtmZoneFor(o.lat_deg, o.lon_deg);
  EXPECT_EQ(info.epsg, zone.Epsg());
  EXPECT_EQ(info.bands, 3);
  const double e = std::stod(poses[0][2]), n = std::stod(poses[0][3]);
  const Eigen::Vector2d px = info.PixelFromGeo(e, n);
  EXPECT_GT(px.x(), 0);
  EXPECT_LT(px.x(), info.width);
  EXPECT_GT(px.y(), 0);
  EXPECT_LT(px.y(), info.height);

  // HDF5 layout with the C API: names, dtypes, sorted t, ms_map_idx.
  const hid_t file = H5Fopen((seq + "/events.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(file, 0);
  const auto x = ReadDataset<uint16_t>(file, "/prophesee/left/x", H5T_INTEGER, 2, H5T_SGN_NONE,
                                       H5T_NATIVE_UINT16);
  const auto y = ReadDataset<uint16_t>(file, "/prophesee/left/y", H5T_INTEGER, 2, H5T_SGN_NONE,
                                       H5T_NATIVE_UINT16);
  const auto t =
      ReadDataset<int64_t>(file, "/prophesee/left/t", H5T_INTEGER, 8, H5T_SGN_2, H5T_NATIVE_INT64);
  const auto p =
      ReadDataset<int8_t>(file, "/prophesee/left/p", H5T_INTEGER, 1, H5T_SGN_2, H5T_NATIVE_INT8);
  const auto ms = ReadDataset<uint64_t>(file, "/prophesee/left/ms_map_idx", H5T_INTEGER, 8,
                                        H5T_SGN_NONE, H5T_NATIVE_UINT64);
  H5Fclose(file);
  ASSERT_EQ(static_cast<int64_t>(t.size()), s.events);
  ASSERT_EQ(x.size(), t.size());
  ASSERT_EQ(y.size(), t.size());
  ASSERT_EQ(p.size(), t.size());
  int64_t on = 0;
  for (size_t i = 0; i < t.size(); ++i) {
    ASSERT_LT(x[i], 160);
    ASSERT_LT(y[i], 120);
    ASSERT_TRUE(p[i] == 0 || p[i] == 1);
    on += p[i];
    if (i > 0) ASSERT_LE(t[i - 1], t[i]);
  }
  EXPECT_GT(on, s.events / 5);
  EXPECT_LT(on, s.events * 4 / 5);
  ASSERT_FALSE(ms.empty());
  for (size_t k = 0; k < ms.size(); ++k) {
    // Entry k = first index with t >= k ms.
    const auto first = std::lower_bound(t.begin(), t.end(), static_cast<int64_t>(k) * 1000);
    ASSERT_EQ(ms[k], static_cast<uint64_t>(first - t.begin())) << k;
  }
  // The reader of the event-I/O engineer opens it too.
  auto reader = OpenEventsH5(seq + "/events.h5");
  EXPECT_EQ(reader->Info().geometry.width, 160);
  // Triggers = the event camera's sync pulses (its clock is the reference).
  std::string sync_header;
  const auto sync_rows = ReadCsvRows(seq + "/sync/events.csv", &sync_header);
  const auto triggers = reader->Triggers();
  ASSERT_EQ(triggers.size(), sync_rows.size());
  EXPECT_NEAR(triggers[5].t_us * 1e-6, std::stod(sync_rows[5][0]), 2e-6);
  // The EVT3 copy decodes to the same events.
  auto raw = OpenEventReader(seq + "/events.raw");
  std::vector<Event> raw_events;
  raw->ReadWindow(0, 1000000000LL, &raw_events);
  ASSERT_EQ(raw_events.size(), t.size());
  for (size_t i = 0; i < t.size(); i += 97) {
    EXPECT_EQ(raw_events[i].t_us, t[i]);
  }
  EXPECT_EQ(raw->Triggers().size(), sync_rows.size());

  // meta.json reproduces the options.
  const SimulatorOptions back = ReadSimulatorOptions(seq + "/truth/meta.json");
  EXPECT_EQ(back.seed, 3u);
  EXPECT_EQ(back.event_width, 160);
  EXPECT_DOUBLE_EQ(back.flight.altitude_m, o.flight.altitude_m);
  // The truth renderer reproduces the written truth/cam0 frame.
  const auto truth_frames = ReadCsvRows(seq + "/truth/cam0/frames.csv", &header);
  ASSERT_FALSE(truth_frames.empty());
  const cv::Mat written =
      cv::imread(seq + "/truth/cam0/" + truth_frames[2][0], cv::IMREAD_UNCHANGED);
  const cv::Mat again = RenderTruthIntensity(seq, std::stod(truth_frames[2][1]));
  ASSERT_EQ(written.size(), again.size());
  cv::Mat diff;
  cv::absdiff(written, again, diff);
  EXPECT_LE(cv::norm(diff, cv::NORM_INF), 1.0);
}

}  // namespace
}  // namespace evortho
