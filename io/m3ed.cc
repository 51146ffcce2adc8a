#include "io/m3ed.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "core/logging.h"
#include "io/events_h5.h"
#include "io/hdf5_util_internal.h"

namespace evortho {
namespace {

using hdf5::H5Id;

std::string Join(const std::string& group, const std::string& name) {
  if (!group.empty() && group.back() == '/') return group + name;
  return group + "/" + name;
}

std::string ShapeText(const std::vector<hsize_t>& dims) {
  if (dims.empty()) return "scalar";
  std::ostringstream s;
  s << "[";
  for (size_t i = 0; i < dims.size(); ++i) s << (i ? ", " : "") << dims[i];
  s << "]";
  return s.str();
}

// An open dataset with its shape and type class.
struct Dataset {
  H5Id id;
  std::string name;
  std::vector<hsize_t> dims;
  H5T_class_t type_class = H5T_NO_CLASS;
  std::string type_name;

  hsize_t rows() const { return dims.empty() ? 1 : dims[0]; }
  hsize_t count() const {
    hsize_t n = 1;
    for (hsize_t d : dims) n *= d;
    return n;
  }
};

// Reads the file's datasets with evortho::Error naming file and dataset.
class H5File {
 public:
  explicit H5File(const std::string& path) : path_(path) {
    hdf5::PrepareHdf5();
    if (!std::filesystem::exists(path)) throw Error("file not found", path);
    if (!IsHdf5File(path)) throw Error("not an HDF5 file", path);
    file_ = H5Id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!file_.valid()) throw Error("cannot open HDF5 file (corrupt?)", path);
    std::error_code ec;
    file_bytes_ = std::filesystem::file_size(path, ec);
    if (ec) file_bytes_.reset();
  }

  const std::string& path() const { return path_; }
  hid_t get() const { return file_.get(); }
  bool Exists(const std::string& name) const { return hdf5::PathExists(file_.get(), name); }

  Dataset Open(const std::string& name) const {
    if (!Exists(name)) throw Error("missing dataset " + name, path_, name);
    Dataset d;
    d.name = name;
    d.id = H5Id(H5Dopen2(file_.get(), name.c_str(), H5P_DEFAULT), H5Dclose);
    if (!d.id.valid())
      throw Error("cannot open dataset " + name + " (not a dataset?)", path_, name);
    H5Id dcpl(H5Dget_create_plist(d.id.get()), H5Pclose);
    hdf5::CheckFiltersAvailable(dcpl.get(), path_, name);
    d.dims = hdf5::Dims(d.id.get());
    H5Id type(H5Dget_type(d.id.get()), H5Tclose);
    d.type_class = H5Tget_class(type.get());
    d.type_name = hdf5::TypeName(type.get());
    return d;
  }

  // `expected`: one entry per dimension, -1 = any size.
  void RequireShape(const Dataset& d, const std::vector<long long>& expected,
                    const std::string& what) const {
    bool ok = d.dims.size() == expected.size();
    for (size_t i = 0; ok && i < expected.size(); ++i)
      ok = expected[i] < 0 || d.dims[i] == static_cast<hsize_t>(expected[i]);
    if (!ok)
      throw Error(Str() << "dataset " << d.name << " must have shape " << what << ", found "
                        << ShapeText(d.dims),
                  path_, d.name);
  }

  void RequireNumeric(const Dataset& d, bool integer_only) const {
    const bool ok = d.type_class == H5T_INTEGER || (!integer_only && d.type_class == H5T_FLOAT);
    if (!ok)
      throw Error(Str() << "dataset " << d.name << " must hold "
                        << (integer_only ? "integers" : "numbers") << ", found " << d.type_name,
                  path_, d.name);
  }

  // A corrupt dataspace can claim any size (a fuzzed file claimed 2^61
  // elements): refuse what the file cannot hold even compressed 16:1, before
  // allocating for it.
  void RequirePlausibleSize(const Dataset& d, size_t element_bytes) const {
    double bytes = static_cast<double>(element_bytes);
    for (hsize_t n : d.dims) bytes *= static_cast<double>(n);
    const double file_bytes = static_cast<double>(file_bytes_.value_or(0));
    const double limit = 16.0 * file_bytes + static_cast<double>(64 << 20);
    if (bytes > limit)
      throw Error(Str() << "dataset " << d.name << " claims shape " << ShapeText(d.dims) << " ("
                        << bytes / 1048576.0 << " MB), more than the file can hold",
                  path_, d.name);
  }

  std::vector<double> ReadDoubles(const Dataset& d) const {
    RequireNumeric(d, false);
    RequirePlausibleSize(d, sizeof(double));
    std::vector<double> v(d.count());
    Read(d, H5T_NATIVE_DOUBLE, v.data(), v.size());
    return v;
  }
  std::vector<int64_t> ReadInt64(const Dataset& d) const {
    RequireNumeric(d, true);
    RequirePlausibleSize(d, sizeof(int64_t));
    std::vector<int64_t> v(d.count());
    Read(d, H5T_NATIVE_INT64, v.data(), v.size());
    return v;
  }
  std::vector<uint64_t> ReadUint64(const Dataset& d) const {
    RequireNumeric(d, true);
    RequirePlausibleSize(d, sizeof(uint64_t));
    std::vector<uint64_t> v(d.count());
    Read(d, H5T_NATIVE_UINT64, v.data(), v.size());
    return v;
  }

  // Calibration strings ("radtan", "pinhole") are short.
  static constexpr hsize_t kMaxStringBytes = 1 << 20;

  // A stored variable-length string read from the file's bytes (HDF5 file
  // format spec, "Variable-length data" and "Global Heap"), every length and
  // address checked against the file. Empty: not stored contiguously in this
  // file (compact or external storage, not what h5py writes): libhdf5 reads it.
  std::optional<std::string> ReadStoredVlenString(const Dataset& d) const {
    H5Id dcpl(H5Dget_create_plist(d.id.get()), H5Pclose);
    if (!dcpl.valid() || H5Pget_layout(dcpl.get()) != H5D_CONTIGUOUS) return std::nullopt;
    const haddr_t offset = H5Dget_offset(d.id.get());
    if (offset == HADDR_UNDEF) return std::nullopt;
    size_t addr_bytes = 8, size_bytes = 8;
    H5Id fcpl(H5Fget_create_plist(file_.get()), H5Pclose);
    if (!fcpl.valid() || H5Pget_sizes(fcpl.get(), &addr_bytes, &size_bytes) < 0 || addr_bytes > 8 ||
        size_bytes > 8)
      return std::nullopt;
    if (!file_bytes_) return std::nullopt;
    const uint64_t file_bytes = *file_bytes_;
    std::ifstream in(path_, std::ios::binary);
    const auto corrupt = [&](const std::string& what) {
      return Error(Str() << "dataset " << d.name << ": " << what << " (corrupt file)", path_,
                   d.name);
    };
    const auto read_le = [&](uint64_t at, size_t n) {
      unsigned char b[8] = {0, 0, 0, 0, 0, 0, 0, 0};
      if (at > file_bytes || n > file_bytes - at || !in.seekg(static_cast<std::streamoff>(at)) ||
          !in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(n)))
        throw corrupt(Str() << "reads beyond the end of the file at byte " << at);
      uint64_t v = 0;
      for (size_t i = 0; i < n; ++i) v |= static_cast<uint64_t>(b[i]) << (8 * i);
      return v;
    };
    // The element: sequence length (4), then the global heap ID (collection
    // address, object index 4). The collection: "GCOL", version, 3 reserved,
    // its size, then objects (index 2, references 2, reserved 4, size, data
    // padded to 8 bytes); index 0 is the free space that ends it.
    const uint64_t length = read_le(offset, 4);
    if (length > kMaxStringBytes)
      throw Error(Str() << "dataset " << d.name << " claims a string of " << length
                        << " bytes (corrupt file?)",
                  path_, d.name);
    const uint64_t collection = read_le(offset + 4, addr_bytes);
    const uint64_t index = read_le(offset + 4 + addr_bytes, 4);
    if (length == 0) return std::string();
    if (read_le(collection, 4) != 0x4c4f4347u)  // "GCOL"
      throw corrupt("its string points to no global heap collection");
    const uint64_t collection_bytes = read_le(collection + 8, size_bytes);
    if (collection_bytes > file_bytes - collection)
      throw corrupt("its global heap collection runs beyond the end of the file");
    const uint64_t end = collection + collection_bytes;
    uint64_t at = collection + 8 + size_bytes;
    while (at + 8 + size_bytes <= end) {
      const uint64_t object = read_le(at, 2);
      const uint64_t object_bytes = read_le(at + 8, size_bytes);
      const uint64_t data = at + 8 + size_bytes;
      if (object == 0 || object_bytes > end - data) break;
      if (object == index) {
        if (length > object_bytes) throw corrupt("its string is longer than its heap object");
        std::string out(length, '\0');
        if (!in.seekg(static_cast<std::streamoff>(data)) ||
            !in.read(out.data(), static_cast<std::streamsize>(length)))
          throw corrupt("its string cannot be read");
        return out;
      }
      at = data + ((object_bytes + 7) / 8) * 8;
    }
    throw corrupt(Str() << "its string's heap object " << index << " is not in its collection");
  }

  // A scalar (or one-element) string, variable or fixed length (h5py writes
  // Python str as variable-length UTF-8).
  std::string ReadString(const Dataset& d) const {
    if (d.type_class != H5T_STRING || d.count() != 1)
      throw Error("dataset " + d.name + " must hold one string", path_, d.name);
    H5Id type(H5Dget_type(d.id.get()), H5Tclose);
    H5Id mem(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_cset(mem.get(), H5Tget_cset(type.get()));
    std::string out;
    if (H5Tis_variable_str(type.get()) > 0) {
      // Read from the file itself when stored contiguously: libhdf5 allocates
      // whatever length a corrupt element claims and follows a corrupt heap
      // ID into a SEGV (H5HG_read, found by fuzzing).
      if (std::optional<std::string> direct = ReadStoredVlenString(d)) {
        out = std::move(*direct);
        while (!out.empty() && (out.back() == ' ' || out.back() == '\0')) out.pop_back();
        return out;
      }
      H5Tset_size(mem.get(), H5T_VARIABLE);
      char* p = nullptr;
      if (H5Dread(d.id.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, &p) < 0)
        throw Error("cannot read dataset " + d.name, path_, d.name);
      if (p) out = p;
      H5free_memory(p);
    } else {
      const size_t size = H5Tget_size(type.get());
      if (size > kMaxStringBytes)
        throw Error(Str() << "dataset " << d.name << " holds a string of " << size
                          << " bytes (corrupt file?)",
                    path_, d.name);
      H5Tset_size(mem.get(), size + 1);
      H5Tset_strpad(mem.get(), H5T_STR_NULLTERM);
      std::vector<char> buf(size + 1, '\0');
      if (H5Dread(d.id.get(), mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()) < 0)
        throw Error("cannot read dataset " + d.name, path_, d.name);
      out = buf.data();
    }
    while (!out.empty() && (out.back() == ' ' || out.back() == '\0')) out.pop_back();
    return out;
  }

  void RequireSorted(const std::vector<int64_t>& t, const std::string& name) const {
    for (size_t i = 1; i < t.size(); ++i)
      if (t[i] < t[i - 1])
        throw Error(Str() << "dataset " << name << " is not sorted at index " << i << " (" << t[i]
                          << " us after " << t[i - 1] << " us)",
                    path_, name);
  }

  void RequireRows(const Dataset& d, hsize_t rows, const Dataset& ref) const {
    if (d.rows() != rows)
      throw Error(Str() << "dataset " << d.name << " has " << d.rows() << " rows but " << ref.name
                        << " has " << rows,
                  path_, d.name);
  }

 private:
  void Read(const Dataset& d, hid_t mem_type, void* out, size_t n) const {
    if (n == 0) return;
    if (H5Dread(d.id.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, out) < 0)
      throw Error("cannot read dataset " + d.name + " (corrupt file or unavailable filter)", path_,
                  d.name);
  }

  std::string path_;
  H5Id file_;
  std::optional<uint64_t> file_bytes_;  // size of the file, read once (unknown: nullopt)
};

// Kalibr's names, also in the "pinhole-radtan" form of kalibr_calibrate_cameras
// --models.
DistortionModel ParseDistortion(std::string name, const std::string& file,
                                const std::string& dataset) {
  const size_t dash = name.find('-');
  if (dash != std::string::npos) name = name.substr(dash + 1);
  if (name == "equi") name = "equidistant";
  try {
    return DistortionModelFromName(name);
  } catch (const Error& e) {
    throw Error(e.message(), file, dataset);
  }
}

// 4x4 rigid transform; rejects a bad last row or a non-rotation.
Rigid3d ReadTransform(const H5File& f, const std::string& name) {
  const Dataset d = f.Open(name);
  f.RequireShape(d, {4, 4}, "[4, 4]");
  const std::vector<double> v = f.ReadDoubles(d);
  Eigen::Matrix4d m;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = v[r * 4 + c];
  const Eigen::Matrix3d rot = m.topLeftCorner<3, 3>();
  const double ortho = (rot * rot.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const bool last_row_ok = (m.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() < 1e-9;
  if (!m.allFinite() || !last_row_ok || ortho > 1e-4 || rot.determinant() < 0)
    throw Error("dataset " + name + " is not a rigid 4x4 transform", f.path(), name);
  return Rigid3d::FromMatrix(m);
}

Camera ReadCalibCamera(const H5File& f, const std::string& group) {
  const std::string calib = Join(group, "calib");
  Camera cam;
  const Dataset intr = f.Open(Join(calib, "intrinsics"));
  f.RequireShape(intr, {4}, "[4] = fx, fy, cx, cy");
  const std::vector<double> k = f.ReadDoubles(intr);
  cam.fx = k[0];
  cam.fy = k[1];
  cam.cx = k[2];
  cam.cy = k[3];
  const Dataset res = f.Open(Join(calib, "resolution"));
  f.RequireShape(res, {2}, "[2] = width, height");
  const std::vector<int64_t> wh = f.ReadInt64(res);
  cam.width = static_cast<int>(wh[0]);
  cam.height = static_cast<int>(wh[1]);
  if (f.Exists(Join(calib, "camera_model"))) {
    const Dataset cm = f.Open(Join(calib, "camera_model"));
    const std::string model = f.ReadString(cm);
    if (model != "pinhole")
      throw Error("camera model '" + model + "' is not supported (pinhole)", f.path(), cm.name);
  }
  const Dataset dm = f.Open(Join(calib, "distortion_model"));
  cam.distortion = ParseDistortion(f.ReadString(dm), f.path(), dm.name);
  const Dataset dc = f.Open(Join(calib, "distortion_coeffs"));
  const std::vector<double> c = f.ReadDoubles(dc);
  const size_t expected = cam.distortion == DistortionModel::kNone ? 0 : 4;
  const bool zeros = std::all_of(c.begin(), c.end(), [](double x) { return x == 0; });
  if (dc.dims.size() != 1 || (c.size() != expected && !zeros))
    throw Error(Str() << "dataset " << dc.name << " must hold " << expected << " coefficients for "
                      << DistortionModelName(cam.distortion) << ", found " << ShapeText(dc.dims),
                f.path(), dc.name);
  for (size_t i = 0; i < std::min<size_t>(4, c.size()); ++i) cam.coeffs[i] = c[i];
  std::string error;
  if (!cam.IsValid(&error)) throw Error("invalid calibration: " + error, f.path(), calib);
  return cam;
}

}  // namespace

bool M3edOptions::Check(std::string* error) const {
  auto fail = [&](const std::string& m) {
    if (error) *error = m;
    return false;
  };
  if (event_group.empty() || event_group[0] != '/')
    return fail("event_group must be an absolute HDF5 path");
  for (const std::string& g : frame_groups)
    if (g.empty() || g[0] != '/') return fail("frame_groups must be absolute HDF5 paths");
  return true;
}

class M3edRecording::Impl {
 public:
  Impl(const std::string& path, const M3edOptions& options) : options_(options), file_(path) {
    std::string error;
    if (!options.Check(&error)) throw Error("invalid M3ED options: " + error, path);
    OpenFrames();
  }

  const std::string& path() const { return file_.path(); }

  std::unique_ptr<EventReader> OpenEvents() const {
    return OpenEventsH5(file_.path(), options_.event_group);
  }

  void OpenFrames() {
    for (const std::string& g : options_.frame_groups) {
      if (file_.Exists(Join(g, "data"))) {
        frame_group_ = g;
        break;
      }
    }
    if (frame_group_.empty()) return;
    frames_ = file_.Open(Join(frame_group_, "data"));
    const Dataset& d = frames_;
    const bool rank_ok = d.dims.size() == 4 || d.dims.size() == 3;
    if (!rank_ok || d.type_class != H5T_INTEGER || d.type_name != "u8" ||
        (d.dims.size() == 4 && d.dims[3] != 1 && d.dims[3] != 3))
      throw Error(Str() << "dataset " << d.name
                        << " must be u8 [N, H, W, 3] or [N, H, W, 1], found " << d.type_name << " "
                        << ShapeText(d.dims),
                  file_.path(), d.name);
    height_ = static_cast<int>(d.dims[1]);
    width_ = static_cast<int>(d.dims[2]);
    channels_ = d.dims.size() == 4 ? static_cast<int>(d.dims[3]) : 1;
    // /ovc/ts is shared by the OVC imagers (the frame group's parent).
    const std::string parent = frame_group_.substr(0, frame_group_.find_last_of('/'));
    const Dataset ts = file_.Open(Join(parent.empty() ? "/" : parent, "ts"));
    file_.RequireShape(ts, {-1}, "[N]");
    if (ts.rows() != d.rows())
      throw Error(Str() << "frame count mismatch: " << d.name << " has " << d.rows()
                        << " frames but " << ts.name << " has " << ts.rows() << " times",
                  file_.path(), ts.name);
    frame_ts_us_ = file_.ReadInt64(ts);
    file_.RequireSorted(frame_ts_us_, ts.name);
    // "/prophesee/left" -> "ts_map_prophesee_left_t".
    std::string suffix = options_.event_group;
    std::replace(suffix.begin(), suffix.end(), '/', '_');
    const std::string map_name = Join(parent.empty() ? "/" : parent, "ts_map" + suffix + "_t");
    if (file_.Exists(map_name)) {
      const Dataset map = file_.Open(map_name);
      file_.RequireShape(map, {-1}, "[N]");
      file_.RequireRows(map, ts.rows(), ts);
      frame_event_index_ = file_.ReadUint64(map);
      for (size_t i = 1; i < frame_event_index_.size(); ++i)
        if (frame_event_index_[i] < frame_event_index_[i - 1])
          throw Error(Str() << "dataset " << map_name << " is not monotonic at index " << i,
                      file_.path(), map_name);
    }
  }

  cv::Mat ReadFrame(size_t i) {
    if (frame_group_.empty())
      throw Error(
          "the recording holds no frames (no <group>/data for any "
          "of the frame groups)",
          file_.path());
    if (i >= frame_ts_us_.size())
      throw Error(Str() << "frame " << i << " out of range (" << frame_ts_us_.size() << " frames)",
                  file_.path(), frames_.name);
    cv::Mat frame(height_, width_, CV_8UC(channels_));
    const int rank = static_cast<int>(frames_.dims.size());
    const hsize_t start[4] = {static_cast<hsize_t>(i), 0, 0, 0};
    const hsize_t count[4] = {1, static_cast<hsize_t>(height_), static_cast<hsize_t>(width_),
                              static_cast<hsize_t>(channels_)};
    hdf5::CheckStoredChunkSizes(frames_.id.get(), std::vector<hsize_t>(start, start + rank),
                                std::vector<hsize_t>(count, count + rank), file_.path(),
                                frames_.name);
    H5Id fspace(H5Dget_space(frames_.id.get()), H5Sclose);
    H5Id mspace(H5Screate_simple(rank, count, nullptr), H5Sclose);
    if (H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0 ||
        H5Dread(frames_.id.get(), H5T_NATIVE_UINT8, mspace.get(), fspace.get(), H5P_DEFAULT,
                frame.data) < 0)
      throw Error(Str() << "cannot read frame " << i << " (corrupt file or unavailable filter)",
                  file_.path(), frames_.name);
    if (channels_ == 3 && options_.stored_color_order == M3edOptions::ColorOrder::kRgb)
      cv::cvtColor(frame, frame, cv::COLOR_RGB2BGR);
    return frame;
  }

  std::vector<ImuRateSample> ReadImu() const {
    std::vector<ImuRateSample> out;
    const std::string g = "/ovc/imu";
    if (!file_.Exists(g)) return out;
    const Dataset ts = file_.Open(Join(g, "ts"));
    file_.RequireShape(ts, {-1}, "[M]");
    const Dataset omega = file_.Open(Join(g, "omega"));
    file_.RequireShape(omega, {-1, 3}, "[M, 3]");
    file_.RequireRows(omega, ts.rows(), ts);
    const std::vector<int64_t> t = file_.ReadInt64(ts);
    const std::vector<double> w = file_.ReadDoubles(omega);
    std::vector<double> a;
    if (file_.Exists(Join(g, "accel"))) {
      const Dataset accel = file_.Open(Join(g, "accel"));
      file_.RequireShape(accel, {-1, 3}, "[M, 3]");
      file_.RequireRows(accel, ts.rows(), ts);
      a = file_.ReadDoubles(accel);
    }
    size_t dropped = 0;
    std::vector<int64_t> kept_t;
    for (size_t i = 0; i < t.size(); ++i) {
      ImuRateSample s;
      s.omega_rad_s = Eigen::Vector3d(w[3 * i], w[3 * i + 1], w[3 * i + 2]);
      if (t[i] == std::numeric_limits<int64_t>::min() || !s.omega_rad_s.allFinite()) {
        ++dropped;
        continue;
      }
      if (!a.empty()) s.accel_m_s2 = Eigen::Vector3d(a[3 * i], a[3 * i + 1], a[3 * i + 2]);
      s.t_s = t[i] * 1e-6;
      kept_t.push_back(t[i]);
      out.push_back(s);
    }
    file_.RequireSorted(kept_t, ts.name);
    if (dropped > 0)
      LogWarning("m3ed", Str() << "dropped " << dropped << " of " << t.size()
                               << " IMU rows without data (NaN) in " << file_.path());
    return out;
  }

  bool has_calibration() const {
    const std::string frame_calib = Join(frame_group_, "calib");
    return file_.Exists(Join(options_.event_group, "calib")) &&
           (frame_group_.empty() || file_.Exists(frame_calib));
  }

  std::vector<KalibrCamera> CameraChain() const {
    std::vector<KalibrCamera> chain;
    const std::string imu_t = "/ovc/imu/calib/T_to_prophesee_left";
    std::optional<Rigid3d> pl_from_imu;
    if (file_.Exists(imu_t)) pl_from_imu = ReadTransform(file_, imu_t);
    std::vector<std::string> groups = {options_.event_group};
    if (!frame_group_.empty()) groups.push_back(frame_group_);
    std::optional<Rigid3d> prev_from_pl;
    for (size_t n = 0; n < groups.size(); ++n) {
      KalibrCamera kc;
      kc.name = Str() << "cam" << n;
      kc.rostopic = groups[n];
      kc.camera = ReadCalibCamera(file_, groups[n]);
      kc.camera.camera_id = static_cast<int>(n);
      const Rigid3d pl_from_cam =
          ReadTransform(file_, Join(groups[n], "calib/T_to_prophesee_left"));
      const Rigid3d cam_from_pl = pl_from_cam.Inverse();
      // T_cn_cnm1 = cam_n_from_pl * pl_from_cam_{n-1}.
      if (prev_from_pl) kc.cn_from_cnm1 = cam_from_pl * prev_from_pl->Inverse();
      if (pl_from_imu) kc.cam_from_imu = cam_from_pl * *pl_from_imu;
      prev_from_pl = cam_from_pl;
      chain.push_back(kc);
    }
    return chain;
  }

  std::vector<GnssSample> ReadGnss() const;
  std::vector<RangeSample> ReadRange() const;
  std::string Describe() const;

  M3edOptions options_;
  H5File file_;
  std::string frame_group_;
  Dataset frames_;
  int width_ = 0, height_ = 0, channels_ = 0;
  std::vector<int64_t> frame_ts_us_;
  std::vector<uint64_t> frame_event_index_;
};

std::vector<GnssSample> M3edRecording::Impl::ReadGnss() const {
  std::vector<GnssSample> out;
  const std::string g = "/ublox";
  if (!file_.Exists(g)) return out;
  const Dataset ts = file_.Open(Join(g, "ts"));
  file_.RequireShape(ts, {-1}, "[K]");
  const Dataset fix = file_.Open(Join(g, "fix"));
  file_.RequireShape(fix, {-1, 3}, "[K, 3] = lat, lon, alt");
  file_.RequireRows(fix, ts.rows(), ts);
  const std::vector<int64_t> t = file_.ReadInt64(ts);
  const std::vector<double> f = file_.ReadDoubles(fix);
  std::vector<double> h_acc, v_acc;
  auto optional_column = [&](const std::string& name, std::vector<double>* v) {
    if (!file_.Exists(Join(g, name))) return;
    const Dataset d = file_.Open(Join(g, name));
    file_.RequireShape(d, {-1}, "[K]");
    file_.RequireRows(d, ts.rows(), ts);
    *v = file_.ReadDoubles(d);
  };
  optional_column("h_acc", &h_acc);
  optional_column("v_acc", &v_acc);
  if (h_acc.empty() && v_acc.empty() && file_.Exists(Join(g, "covariance"))) {
    // NavSatFix position_covariance, ENU row-major, m^2.
    const Dataset d = file_.Open(Join(g, "covariance"));
    file_.RequireShape(d, {-1, 9}, "[K, 9]");
    file_.RequireRows(d, ts.rows(), ts);
    const std::vector<double> c = file_.ReadDoubles(d);
    for (size_t i = 0; i < ts.rows(); ++i) {
      h_acc.push_back(std::sqrt(0.5 * (c[9 * i] + c[9 * i + 4])));  // as NavSatFix::h_acc_m
      v_acc.push_back(std::sqrt(c[9 * i + 8]));
    }
  }
  std::vector<int64_t> kept_t;
  for (size_t i = 0; i < t.size(); ++i) {
    GnssSample s;
    s.t_s = t[i] * 1e-6;
    s.geodetic = {f[3 * i], f[3 * i + 1], f[3 * i + 2]};
    if (!std::isfinite(s.geodetic.lat_deg) || !std::isfinite(s.geodetic.lon_deg) ||
        !std::isfinite(s.geodetic.alt_m))
      continue;  // no fix
    if (std::abs(s.geodetic.lat_deg) > 90 || std::abs(s.geodetic.lon_deg) > 180)
      throw Error(Str() << "fix " << i << " has latitude/longitude out of range ("
                        << s.geodetic.lat_deg << ", " << s.geodetic.lon_deg << ")",
                  file_.path(), fix.name);
    if (!h_acc.empty()) s.h_acc_m = h_acc[i];
    if (!v_acc.empty()) s.v_acc_m = v_acc[i];
    kept_t.push_back(t[i]);
    out.push_back(s);
  }
  file_.RequireSorted(kept_t, ts.name);
  return out;
}

std::vector<RangeSample> M3edRecording::Impl::ReadRange() const {
  std::vector<RangeSample> out;
  std::string g;
  for (const char* candidate : {"/sf000", "/range"})
    if (file_.Exists(candidate)) {
      g = candidate;
      break;
    }
  if (g.empty()) return out;
  const Dataset ts = file_.Open(Join(g, "ts"));
  file_.RequireShape(ts, {-1}, "[K]");
  const Dataset range = file_.Open(Join(g, "range"));
  file_.RequireShape(range, {-1}, "[K]");
  file_.RequireRows(range, ts.rows(), ts);
  const std::vector<int64_t> t = file_.ReadInt64(ts);
  file_.RequireSorted(t, ts.name);
  const std::vector<double> r = file_.ReadDoubles(range);
  out.resize(t.size());
  for (size_t i = 0; i < t.size(); ++i) out[i] = {t[i] * 1e-6, r[i]};
  return out;
}

namespace {

struct DescribeState {
  std::ostringstream* out;
};

herr_t DescribeLink(hid_t group, const char* name, const H5L_info_t* info, void* data) {
  if (info->type != H5L_TYPE_HARD) return 0;
  auto* state = static_cast<DescribeState*>(data);
  H5Id obj(H5Oopen(group, name, H5P_DEFAULT), H5Oclose);
  if (!obj.valid() || H5Iget_type(obj.get()) != H5I_DATASET) return 0;
  H5Id type(H5Dget_type(obj.get()), H5Tclose);
  H5Id dcpl(H5Dget_create_plist(obj.get()), H5Pclose);
  std::ostringstream line;
  line << "  /" << name << "  " << hdf5::TypeName(type.get()) << " "
       << ShapeText(hdf5::Dims(obj.get()));
  if (H5Pget_layout(dcpl.get()) == H5D_CHUNKED) {
    hsize_t chunk[32];
    const int nd = H5Pget_chunk(dcpl.get(), 32, chunk);
    line << " chunks " << ShapeText(std::vector<hsize_t>(chunk, chunk + std::max(nd, 0)));
  }
  const std::string filters = hdf5::FilterPipeline(dcpl.get());
  if (!filters.empty()) line << " " << filters;
  *state->out << line.str() << "\n";
  return 0;
}

}  // namespace

std::string M3edRecording::Impl::Describe() const {
  std::ostringstream out;
  out << "M3ED recording " << file_.path() << "\n";
  DescribeState state{&out};
  H5Lvisit(file_.get(), H5_INDEX_NAME, H5_ITER_INC, DescribeLink, &state);
  const std::string ev = options_.event_group;
  std::vector<std::pair<std::string, std::string>> expected = {
      {Join(ev, "t"), "events"},
      {Join(ev, "ms_map_idx"), "event millisecond index"},
      {Join(ev, "calib"), "event camera calibration"},
      {"/ovc/imu/ts", "IMU"},
      {"/ovc/imu/calib/T_to_prophesee_left", "IMU-camera calibration"},
      {"/ublox/fix", "GNSS (pass --gnss)"},
  };
  if (frame_group_.empty()) {
    expected.push_back(
        {Join(options_.frame_groups.empty() ? std::string("/ovc/rgb") : options_.frame_groups[0],
              "data"),
         "frames"});
  } else {
    expected.push_back({Join(frame_group_, "calib"), "frame camera calibration"});
    if (frame_event_index_.empty()) expected.push_back({"/ovc/ts_map_*_t", "frame-to-event index"});
    out << "frames: " << frame_group_ << " " << frame_ts_us_.size() << " x " << width_ << "x"
        << height_ << "x" << channels_;
    if (!frame_ts_us_.empty())
      out << ", t " << frame_ts_us_.front() * 1e-6 << " .. " << frame_ts_us_.back() * 1e-6 << " s";
    out << "\n";
  }
  const bool has_range = file_.Exists("/sf000") || file_.Exists("/range");
  std::string missing;
  for (const auto& [name, what] : expected)
    if (name.find('*') != std::string::npos || !file_.Exists(name))
      missing += "  " + name + " (" + what + ")\n";
  if (!has_range) missing += "  /sf000 or /range (range finder, optional)\n";
  out << (missing.empty() ? "missing: nothing\n" : "missing:\n" + missing);
  return out.str();
}

M3edRecording::M3edRecording(const std::string& path, const M3edOptions& options)
    : impl_(std::make_unique<Impl>(path, options)) {}
M3edRecording::~M3edRecording() = default;
const std::string& M3edRecording::path() const { return impl_->path(); }
std::unique_ptr<EventReader> M3edRecording::OpenEvents() const { return impl_->OpenEvents(); }
const std::string& M3edRecording::frame_group() const { return impl_->frame_group_; }
size_t M3edRecording::num_frames() const { return impl_->frame_ts_us_.size(); }
int M3edRecording::frame_width() const { return impl_->width_; }
int M3edRecording::frame_height() const { return impl_->height_; }
int M3edRecording::frame_channels() const { return impl_->channels_; }
const std::vector<int64_t>& M3edRecording::frame_times_us() const { return impl_->frame_ts_us_; }
double M3edRecording::FrameTimeS(size_t i) const { return impl_->frame_ts_us_.at(i) * 1e-6; }
std::vector<double> M3edRecording::FrameTimesS() const {
  std::vector<double> t;
  t.reserve(impl_->frame_ts_us_.size());
  for (int64_t us : impl_->frame_ts_us_) t.push_back(us * 1e-6);
  return t;
}
const std::vector<uint64_t>& M3edRecording::frame_event_index() const {
  return impl_->frame_event_index_;
}
cv::Mat M3edRecording::ReadFrame(size_t i) { return impl_->ReadFrame(i); }
std::vector<ImuRateSample> M3edRecording::ReadImu() const { return impl_->ReadImu(); }
bool M3edRecording::has_calibration() const { return impl_->has_calibration(); }
std::vector<KalibrCamera> M3edRecording::CameraChain() const { return impl_->CameraChain(); }
std::vector<GnssSample> M3edRecording::ReadGnss() const { return impl_->ReadGnss(); }
std::vector<RangeSample> M3edRecording::ReadRange() const { return impl_->ReadRange(); }
std::string M3edRecording::Describe() const { return impl_->Describe(); }

bool HasM3edFrames(const std::string& path) {
  hdf5::PrepareHdf5();
  const H5Id file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (file.get() < 0) return false;
  return hdf5::PathExists(file.get(), "/ovc/rgb/data") ||
         hdf5::PathExists(file.get(), "/ovc/left/data");
}

}  // namespace evortho
