#include "tests/io/m3ed_writer.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>

#include "io/hdf5_lzf.h"
#include "io/hdf5_util_internal.h"

namespace evortho::testing {
namespace {

using hdf5::H5Id;

hid_t Checked(hid_t id, const std::string& what) {
  EXPECT_GE(id, 0) << what;
  if (id < 0) throw std::runtime_error("HDF5 failure: " + what);
  return id;
}

void CreateGroups(hid_t file, const std::string& path) {
  if (hdf5::PathExists(file, path)) return;
  H5Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  H5Id g(Checked(H5Gcreate2(file, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                 "create group " + path),
         H5Gclose);
}

std::string Parent(const std::string& path) {
  const size_t slash = path.find_last_of('/');
  return slash == 0 ? "/" : path.substr(0, slash);
}

// Writes a dataset of `dims`; LZF-compressed in chunks of `chunk` when given
// (rosbag2hdf5.py: compression="lzf", maxshape unlimited in the first axis).
void Write(hid_t file, const std::string& path, hid_t file_type, hid_t mem_type,
           const std::vector<hsize_t>& dims, const void* data,
           const std::vector<hsize_t>& chunk = {}) {
  CreateGroups(file, Parent(path));
  std::vector<hsize_t> maxdims = dims;
  if (!chunk.empty()) maxdims[0] = H5S_UNLIMITED;
  H5Id space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), maxdims.data()),
             H5Sclose);
  H5Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!chunk.empty()) {
    H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data());
    Checked(H5Pset_filter(dcpl.get(), kLzfFilterId, H5Z_FLAG_OPTIONAL, 0, nullptr),
            "set LZF on " + path);
  }
  H5Id d(Checked(H5Dcreate2(file, path.c_str(), file_type, space.get(), H5P_DEFAULT, dcpl.get(),
                            H5P_DEFAULT),
                 "create " + path),
         H5Dclose);
  hsize_t n = 1;
  for (hsize_t v : dims) n *= v;
  if (n > 0)
    Checked(H5Dwrite(d.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), "write " + path);
}

void WriteString(hid_t file, const std::string& path, const std::string& s) {
  CreateGroups(file, Parent(path));
  H5Id type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  H5Id space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Id d(Checked(H5Dcreate2(file, path.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                            H5P_DEFAULT),
                 "create " + path),
         H5Dclose);
  const char* p = s.c_str();
  Checked(H5Dwrite(d.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &p), "write " + path);
}

std::vector<double> Flatten(const std::vector<Eigen::Vector3d>& v) {
  std::vector<double> out;
  for (const auto& x : v) out.insert(out.end(), {x.x(), x.y(), x.z()});
  return out;
}

void WriteMatrix4(hid_t file, const std::string& path, const Eigen::Matrix4d& m) {
  double v[16];
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v[r * 4 + c] = m(r, c);
  Write(file, path, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {4, 4}, v);
}

void WriteCalib(hid_t file, const std::string& group, const M3edCalibData& c) {
  const std::string g = group + "/calib";
  const Camera& cam = c.camera;
  const double intrinsics[4] = {cam.fx, cam.fy, cam.cx, cam.cy};
  Write(file, g + "/intrinsics", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {4}, intrinsics);
  const int64_t resolution[2] = {cam.width, cam.height};
  Write(file, g + "/resolution", H5T_STD_I64LE, H5T_NATIVE_INT64, {2}, resolution);
  Write(file, g + "/distortion_coeffs", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {4}, cam.coeffs.data());
  WriteString(file, g + "/distortion_model", c.distortion_model);
  WriteString(file, g + "/camera_model", "pinhole");
  WriteMatrix4(file, g + "/T_to_prophesee_left", c.T_to_prophesee_left);
}

void WriteEvents(hid_t file, const M3edFileData& d) {
  const size_t n = d.events.size();
  std::vector<uint16_t> x(n), y(n);
  std::vector<int64_t> t(n);
  std::vector<int8_t> p(n);
  for (size_t i = 0; i < n; ++i) {
    x[i] = d.events[i].x;
    y[i] = d.events[i].y;
    t[i] = d.events[i].t_us;
    p[i] = d.events[i].p;
  }
  const std::vector<hsize_t> chunk = {static_cast<hsize_t>(d.event_chunk)};
  const std::string g = d.event_group;
  Write(file, g + "/x", H5T_STD_U16LE, H5T_NATIVE_UINT16, {n}, x.data(), chunk);
  Write(file, g + "/y", H5T_STD_U16LE, H5T_NATIVE_UINT16, {n}, y.data(), chunk);
  Write(file, g + "/t", H5T_STD_I64LE, H5T_NATIVE_INT64, {n}, t.data(), chunk);
  Write(file, g + "/p", H5T_STD_I8LE, H5T_NATIVE_INT8, {n}, p.data(), chunk);
  const std::vector<uint64_t> ms = M3edMsMap(t);
  Write(file, g + "/ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, {ms.size()}, ms.data());
}

void WriteFrames(hid_t file, const M3edFileData& d) {
  if (d.frames.empty()) return;
  const cv::Mat& f0 = d.frames[0];
  const hsize_t h = f0.rows, w = f0.cols, c = f0.channels();
  std::vector<uint8_t> buf;
  for (const cv::Mat& f : d.frames) {
    const cv::Mat cont = f.isContinuous() ? f : f.clone();
    buf.insert(buf.end(), cont.data, cont.data + h * w * c);
  }
  Write(file, d.frame_group + "/data", H5T_STD_U8LE, H5T_NATIVE_UINT8, {d.frames.size(), h, w, c},
        buf.data(), {1, h, w, c});
  const std::string ovc = Parent(d.frame_group);
  Write(file, ovc + "/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {d.frame_ts_us.size()},
        d.frame_ts_us.data(), {1024});
  if (d.write_ts_map) {
    std::vector<uint64_t> map;
    for (int64_t ts : d.frame_ts_us)
      map.push_back(std::lower_bound(d.events.begin(), d.events.end(), ts,
                                     [](const Event& e, int64_t v) { return e.t_us < v; }) -
                    d.events.begin());
    std::string suffix = d.event_group;
    std::replace(suffix.begin(), suffix.end(), '/', '_');
    Write(file, ovc + "/ts_map" + suffix + "_t", H5T_STD_U64LE, H5T_NATIVE_UINT64, {map.size()},
          map.data());
  }
}

}  // namespace

std::vector<uint64_t> M3edMsMap(const std::vector<int64_t>& t_us) {
  std::vector<uint64_t> ms;
  if (t_us.empty()) return ms;
  const int64_t k_end = t_us.back() / 1000;
  for (int64_t k = 0; k < k_end; ++k)
    ms.push_back(std::lower_bound(t_us.begin(), t_us.end(), k * 1000) - t_us.begin());
  return ms;
}

void WriteM3edFile(const std::string& path, const M3edFileData& d) {
  hdf5::PrepareHdf5();
  H5Id file(
      Checked(H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), "create " + path),
      H5Fclose);
  const hid_t f = file.get();
  WriteEvents(f, d);
  WriteFrames(f, d);
  if (!d.imu_ts_us.empty()) {
    const hsize_t m = d.imu_ts_us.size();
    Write(f, "/ovc/imu/omega", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {m, 3},
          Flatten(d.imu_omega).data());
    Write(f, "/ovc/imu/accel", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {m, 3},
          Flatten(d.imu_accel).data());
    Write(f, "/ovc/imu/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {m}, d.imu_ts_us.data(), {1024});
  }
  if (d.event_calib) WriteCalib(f, d.event_group, *d.event_calib);
  if (d.frame_calib) WriteCalib(f, d.frame_group, *d.frame_calib);
  if (d.imu_T_to_prophesee_left)
    WriteMatrix4(f, "/ovc/imu/calib/T_to_prophesee_left", *d.imu_T_to_prophesee_left);
  if (!d.gnss_ts_us.empty()) {
    const hsize_t k = d.gnss_ts_us.size();
    Write(f, "/ublox/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {k}, d.gnss_ts_us.data(), {1024});
    Write(f, "/ublox/fix", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {k, 3}, Flatten(d.gnss_fix).data(),
          {1024, 3});
    if (!d.gnss_h_acc.empty())
      Write(f, "/ublox/h_acc", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {k}, d.gnss_h_acc.data());
    if (!d.gnss_v_acc.empty())
      Write(f, "/ublox/v_acc", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {k}, d.gnss_v_acc.data());
  }
  if (!d.range_ts_us.empty()) {
    const hsize_t k = d.range_ts_us.size();
    Write(f, "/sf000/ts", H5T_STD_I64LE, H5T_NATIVE_INT64, {k}, d.range_ts_us.data());
    Write(f, "/sf000/range", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, {k}, d.range_m.data());
  }
}

}  // namespace evortho::testing
