#include "io/events_h5.h"

#include <hdf5.h>
#include <libdeflate.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "core/error.h"
#include "core/logging.h"
#include "io/hdf5_lzf.h"
#include "io/hdf5_util_internal.h"
#include "io/image_io.h"

namespace evortho {
namespace {

using hdf5::H5Id;

void Check(herr_t status, const std::string& what, const std::string& file,
           const std::string& field = "") {
  if (status < 0) throw Error("HDF5 error: " + what, file, field);
}

hid_t CheckId(hid_t id, const std::string& what, const std::string& file,
              const std::string& field = "") {
  if (id < 0) throw Error("HDF5 error: " + what, file, field);
  return id;
}

std::string JoinPath(const std::string& group, const std::string& name) {
  if (!group.empty() && group.back() == '/') return group + name;
  return group + "/" + name;
}

// Creates every group on `path` that does not exist yet.
void CreateGroups(hid_t file, const std::string& path, const std::string& fname) {
  H5Id lcpl(H5Pcreate(H5P_LINK_CREATE), H5Pclose);
  H5Pset_create_intermediate_group(lcpl.get(), 1);
  H5Id g(CheckId(H5Gcreate2(file, path.c_str(), lcpl.get(), H5P_DEFAULT, H5P_DEFAULT),
                 "cannot create group", fname, path),
         H5Gclose);
}

void WriteIntAttribute(hid_t obj, const char* name, int value, const std::string& fname) {
  H5Id space(H5Screate(H5S_SCALAR), H5Sclose);
  H5Id attr(CheckId(H5Acreate2(obj, name, H5T_STD_I32LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    "cannot create attribute", fname, name),
            H5Aclose);
  Check(H5Awrite(attr.get(), H5T_NATIVE_INT, &value), "cannot write attribute", fname, name);
}

// One extendible 1-D dataset, appended in chunk-sized blocks.
struct Column {
  H5Id dset;
  hid_t mem_type = -1;
  size_t elem_size = 0;
  std::string name;
};

Column CreateColumn(hid_t file, const std::string& path, hid_t file_type, hid_t mem_type,
                    size_t elem_size, hsize_t chunk, const EventsH5WriterOptions& options,
                    const std::string& fname) {
  const hsize_t dims[1] = {0};
  const hsize_t maxdims[1] = {H5S_UNLIMITED};
  H5Id space(H5Screate_simple(1, dims, maxdims), H5Sclose);
  H5Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  const hsize_t chunk_dims[1] = {chunk};
  Check(H5Pset_chunk(dcpl.get(), 1, chunk_dims), "cannot set chunking", fname, path);
  using Compression = EventsH5WriterOptions::Compression;
  const bool gzip = options.compression == Compression::kGzip && options.gzip_level > 0;
  const bool lzf = options.compression == Compression::kLzf;
  if ((gzip || lzf) && options.shuffle && elem_size > 1) H5Pset_shuffle(dcpl.get());
  if (gzip)
    Check(H5Pset_deflate(dcpl.get(), options.gzip_level),
          "cannot enable gzip (deflate filter unavailable?)", fname, path);
  if (lzf)  // optional, as h5py sets it: incompressible chunks stay raw
    Check(H5Pset_filter(dcpl.get(), kLzfFilterId, H5Z_FLAG_OPTIONAL, 0, nullptr),
          "cannot enable the LZF filter", fname, path);
  Column c;
  c.dset = H5Id(CheckId(H5Dcreate2(file, path.c_str(), file_type, space.get(), H5P_DEFAULT,
                                   dcpl.get(), H5P_DEFAULT),
                        "cannot create dataset", fname, path),
                H5Dclose);
  c.mem_type = mem_type;
  c.elem_size = elem_size;
  c.name = path;
  return c;
}

void AppendColumn(Column& c, const void* data, size_t n, hsize_t offset, const std::string& fname) {
  if (n == 0) return;
  const hsize_t new_size[1] = {offset + n};
  Check(H5Dset_extent(c.dset.get(), new_size), "cannot extend dataset", fname, c.name);
  H5Id fspace(H5Dget_space(c.dset.get()), H5Sclose);
  const hsize_t start[1] = {offset};
  const hsize_t count[1] = {n};
  Check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, start, nullptr, count, nullptr),
        "cannot select hyperslab", fname, c.name);
  H5Id mspace(H5Screate_simple(1, count, nullptr), H5Sclose);
  Check(H5Dwrite(c.dset.get(), c.mem_type, mspace.get(), fspace.get(), H5P_DEFAULT, data),
        "cannot write dataset", fname, c.name);
}

// Writes a complete (small) 1-D dataset, chunked + compressed when non-empty.
void WriteSmallDataset(hid_t file, const std::string& path, hid_t file_type, hid_t mem_type,
                       size_t elem_size, const void* data, size_t n,
                       const EventsH5WriterOptions& options, const std::string& fname) {
  const hsize_t chunk = std::max<hsize_t>(1, std::min<hsize_t>(n, 1 << 16));
  Column c = CreateColumn(file, path, file_type, mem_type, elem_size, chunk, options, fname);
  AppendColumn(c, data, n, 0, fname);
}

}  // namespace

bool EventsH5WriterOptions::Check(std::string* error) const {
  if (group.empty() || group[0] != '/') {
    if (error) *error = "group must be an absolute HDF5 path";
    return false;
  }
  if (chunk_events < 1) {
    if (error) *error = "chunk_events must be >= 1";
    return false;
  }
  if (compression != Compression::kNone && compression != Compression::kGzip &&
      compression != Compression::kLzf) {
    if (error) *error = "unknown compression";
    return false;
  }
  if (gzip_level < 0 || gzip_level > 9) {
    if (error) *error = "gzip_level must be in 0..9";
    return false;
  }
  return true;
}

bool IsHdf5File(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char sig[8] = {};
  if (!f.read(sig, 8)) return false;
  return std::memcmp(sig, "\x89HDF\r\n\x1a\n", 8) == 0;
}

// ---------------------------------------------------------------- writer ----

class EventsH5Writer::Impl {
 public:
  Impl(const std::string& path, EventGeometry geometry, const EventsH5WriterOptions& options)
      : path_(path), tmp_path_(TemporaryPathFor(path)), geometry_(geometry), options_(options) {
    std::string error;
    if (!options.Check(&error)) throw Error("invalid HDF5 writer options: " + error, path);
    if (geometry.width <= 0 || geometry.height <= 0 || geometry.width > 65536 ||
        geometry.height > 65536)
      throw Error(Str() << "invalid event geometry " << geometry.width << "x" << geometry.height,
                  path, "width/height");
    hdf5::PrepareHdf5();
    file_ = H5Id(CheckId(H5Fcreate(tmp_path_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT),
                         "cannot create file", path),
                 H5Fclose);
    CreateGroups(file_.get(), options.group, path);
    const hsize_t chunk = options.chunk_events;
    x_ = CreateColumn(file_.get(), JoinPath(options.group, "x"), H5T_STD_U16LE, H5T_NATIVE_UINT16,
                      2, chunk, options, path);
    y_ = CreateColumn(file_.get(), JoinPath(options.group, "y"), H5T_STD_U16LE, H5T_NATIVE_UINT16,
                      2, chunk, options, path);
    t_ = CreateColumn(file_.get(), JoinPath(options.group, "t"), H5T_STD_I64LE, H5T_NATIVE_INT64, 8,
                      chunk, options, path);
    p_ = CreateColumn(file_.get(), JoinPath(options.group, "p"), H5T_STD_I8LE, H5T_NATIVE_INT8, 1,
                      chunk, options, path);
    bx_.reserve(chunk);
    by_.reserve(chunk);
    bt_.reserve(chunk);
    bp_.reserve(chunk);
  }

  ~Impl() {
    if (!closed_) {
      x_.dset.Reset();
      y_.dset.Reset();
      t_.dset.Reset();
      p_.dset.Reset();
      file_.Reset();
      std::error_code ec;
      std::filesystem::remove(tmp_path_, ec);
    }
  }

  void Append(const Event* events, size_t n) {
    if (closed_) throw Error("HDF5 writer already closed", path_);
    for (size_t i = 0; i < n; ++i) {
      const Event& e = events[i];
      if (e.t_us < 0) throw Error(Str() << "negative event time " << e.t_us << " us", path_, "t");
      if (e.t_us < last_t_)
        throw Error(
            Str() << "events not sorted by time (" << e.t_us << " us after " << last_t_ << " us)",
            path_, "t");
      if (e.x >= geometry_.width || e.y >= geometry_.height)
        throw Error(Str() << "event at (" << e.x << "," << e.y << ") outside the sensor "
                          << geometry_.width << "x" << geometry_.height,
                    path_, "x/y");
      // ms_map_idx: every millisecond boundary passed by this event points
      // here.
      while (next_ms_ * 1000 <= e.t_us) {
        ms_map_.push_back(static_cast<uint64_t>(count_));
        ++next_ms_;
      }
      last_t_ = e.t_us;
      bx_.push_back(e.x);
      by_.push_back(e.y);
      bt_.push_back(e.t_us);
      bp_.push_back(e.p ? 1 : 0);
      ++count_;
      if (bt_.size() >= static_cast<size_t>(options_.chunk_events)) Flush();
    }
  }

  void AddTriggers(const std::vector<Trigger>& triggers) {
    triggers_.insert(triggers_.end(), triggers.begin(), triggers.end());
  }

  void Close() {
    if (closed_) return;
    Flush();
    // Final entry: the boundary after the last event maps to N.
    ms_map_.push_back(static_cast<uint64_t>(count_));
    const EventsH5WriterOptions& o = options_;
    WriteSmallDataset(file_.get(), JoinPath(o.group, "ms_map_idx"), H5T_STD_U64LE,
                      H5T_NATIVE_UINT64, 8, ms_map_.data(), ms_map_.size(), o, path_);
    if (!triggers_.empty()) {
      std::stable_sort(triggers_.begin(), triggers_.end(),
                       [](const Trigger& a, const Trigger& b) { return a.t_us < b.t_us; });
      std::vector<int64_t> t;
      std::vector<int8_t> p;
      std::vector<int16_t> id;
      for (const Trigger& tr : triggers_) {
        t.push_back(tr.t_us);
        p.push_back(tr.value);
        id.push_back(tr.id);
      }
      const std::string g = JoinPath(o.group, "ext_trigger");
      CreateGroups(file_.get(), g, path_);
      WriteSmallDataset(file_.get(), JoinPath(g, "t"), H5T_STD_I64LE, H5T_NATIVE_INT64, 8, t.data(),
                        t.size(), o, path_);
      WriteSmallDataset(file_.get(), JoinPath(g, "p"), H5T_STD_I8LE, H5T_NATIVE_INT8, 1, p.data(),
                        p.size(), o, path_);
      WriteSmallDataset(file_.get(), JoinPath(g, "id"), H5T_STD_I16LE, H5T_NATIVE_INT16, 2,
                        id.data(), id.size(), o, path_);
    }
    {
      H5Id group(CheckId(H5Gopen2(file_.get(), o.group.c_str(), H5P_DEFAULT), "cannot open group",
                         path_, o.group),
                 H5Gclose);
      WriteIntAttribute(group.get(), "width", geometry_.width, path_);
      WriteIntAttribute(group.get(), "height", geometry_.height, path_);
    }
    x_.dset.Reset();
    y_.dset.Reset();
    t_.dset.Reset();
    p_.dset.Reset();
    Check(H5Fflush(file_.get(), H5F_SCOPE_GLOBAL), "cannot flush file", path_);
    file_.Reset();
    closed_ = true;
    CommitTemporary(tmp_path_, path_);
    LogDebug("events_h5", Str() << "wrote " << count_ << " events, " << triggers_.size()
                                << " triggers to " << path_);
  }

  int64_t num_events() const { return count_; }

 private:
  void Flush() {
    const size_t n = bt_.size();
    if (n == 0) return;
    const hsize_t offset = written_;
    AppendColumn(x_, bx_.data(), n, offset, path_);
    AppendColumn(y_, by_.data(), n, offset, path_);
    AppendColumn(t_, bt_.data(), n, offset, path_);
    AppendColumn(p_, bp_.data(), n, offset, path_);
    written_ += n;
    bx_.clear();
    by_.clear();
    bt_.clear();
    bp_.clear();
  }

  std::string path_, tmp_path_;
  EventGeometry geometry_;
  EventsH5WriterOptions options_;
  H5Id file_;
  Column x_, y_, t_, p_;
  std::vector<uint16_t> bx_, by_;
  std::vector<int64_t> bt_;
  std::vector<int8_t> bp_;
  std::vector<uint64_t> ms_map_;
  std::vector<Trigger> triggers_;
  int64_t count_ = 0;
  hsize_t written_ = 0;
  int64_t next_ms_ = 0;
  int64_t last_t_ = 0;
  bool closed_ = false;
};

EventsH5Writer::EventsH5Writer(const std::string& path, EventGeometry geometry,
                               const EventsH5WriterOptions& options)
    : impl_(std::make_unique<Impl>(path, geometry, options)) {}
EventsH5Writer::~EventsH5Writer() = default;
void EventsH5Writer::Append(const Event* events, size_t n) { impl_->Append(events, n); }
void EventsH5Writer::AddTriggers(const std::vector<Trigger>& triggers) {
  impl_->AddTriggers(triggers);
}
void EventsH5Writer::Close() { impl_->Close(); }
int64_t EventsH5Writer::num_events() const { return impl_->num_events(); }

void WriteEventsH5(const std::string& path, const std::vector<Event>& events,
                   EventGeometry geometry, const EventsH5WriterOptions& options,
                   const std::vector<Trigger>& triggers) {
  EventsH5Writer writer(path, geometry, options);
  writer.Append(events);
  writer.AddTriggers(triggers);
  writer.Close();
}

// ---------------------------------------------------------------- reader ----

namespace {

class EventsH5Reader : public EventReader {
 public:
  EventsH5Reader(const std::string& path, const std::string& group) : path_(path), group_(group) {
    hdf5::PrepareHdf5();
    if (!std::filesystem::exists(path)) throw Error("file not found", path);
    if (!IsHdf5File(path)) throw Error("not an HDF5 file", path);
    H5Id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    file_ = H5Id(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose);
    if (!file_.valid()) throw Error("cannot open HDF5 file (corrupt?)", path);
    if (H5Lexists(file_.get(), group.c_str(), H5P_DEFAULT) <= 0)
      throw Error("missing event group " + group, path, group);

    x_ = OpenColumn("x", /*max_size=*/2, /*allow_signed=*/true);
    y_ = OpenColumn("y", 2, true);
    t_ = OpenColumn("t", 8, true);
    p_ = OpenColumn("p", 8, true);
    num_events_ = static_cast<int64_t>(x_.length);
    for (const ColumnInfo* c : {&y_, &t_, &p_}) {
      if (c->length != x_.length)
        throw Error(
            Str() << "dataset length " << c->length << " differs from x (" << x_.length << ")",
            path_, c->name);
    }
    if (num_events_ > 0) {
      ReadRange(&t_, 0, 1, H5T_NATIVE_INT64, &t_first_);
      ReadRange(&t_, num_events_ - 1, 1, H5T_NATIVE_INT64, &t_last_);
      if (t_last_ < t_first_)
        throw Error("t is not sorted (last event before first)", path_, t_.name);
    }
    ReadMsMap();  // after t: its length is checked against t_last
    ReadGeometry();
  }

  EventStreamInfo Info() override {
    EventStreamInfo info;
    info.format = "hdf5-m3ed";
    info.geometry = geometry_;
    info.num_events = num_events_;
    info.t_first_us = t_first_;
    info.t_last_us = t_last_;
    return info;
  }

  void ReadWindow(int64_t t0_us, int64_t t1_us, std::vector<Event>* events) override {
    if (t1_us <= t0_us || num_events_ == 0) return;
    const int64_t i0 = MsIndexLowerBound(FloorDiv(t0_us, 1000));
    const int64_t i1 = MsIndex(FloorDiv(t1_us - 1, 1000) + 1);
    // Invariant check at the start boundary: the event before i0 (if any)
    // must be earlier than the millisecond the map says it starts.
    const int64_t k0 = std::max<int64_t>(0, FloorDiv(t0_us, 1000));
    if (i0 > 0 && k0 < static_cast<int64_t>(ms_map_.size())) {
      int64_t t_prev = 0;
      ReadRange(&t_, i0 - 1, 1, H5T_NATIVE_INT64, &t_prev);
      if (t_prev >= k0 * 1000)
        throw Error(Str() << "ms_map_idx[" << k0 << "] = " << i0 << " but event " << (i0 - 1)
                          << " has t = " << t_prev << " us >= " << k0 * 1000 << " us",
                    path_, JoinPath(group_, "ms_map_idx"));
    }
    if (i1 <= i0) return;
    constexpr int64_t kBlock = 1 << 20;
    events->reserve(events->size() + (i1 - i0));
    for (int64_t b = i0; b < i1; b += kBlock) {
      ThrowIfCancelled();  // a window can span the whole recording
      const int64_t n = std::min(kBlock, i1 - b);
      bx_.resize(n);
      by_.resize(n);
      bt_.resize(n);
      bp_.resize(n);
      ReadRange(&x_, b, n, H5T_NATIVE_UINT16, bx_.data());
      ReadRange(&y_, b, n, H5T_NATIVE_UINT16, by_.data());
      ReadRange(&t_, b, n, H5T_NATIVE_INT64, bt_.data());
      ReadRange(&p_, b, n, H5T_NATIVE_INT8, bp_.data());
      // Sorted check, then the in-window events are one contiguous run.
      int64_t prev = b == i0 ? INT64_MIN : last_read_t_;
      for (int64_t i = 0; i < n; ++i) {
        if (bt_[i] < prev)
          throw Error(Str() << "t is not sorted at index " << (b + i), path_, t_.name);
        prev = bt_[i];
      }
      last_read_t_ = prev;
      const int64_t lo = std::lower_bound(bt_.begin(), bt_.begin() + n, t0_us) - bt_.begin();
      const int64_t hi = std::lower_bound(bt_.begin() + lo, bt_.begin() + n, t1_us) - bt_.begin();
      const size_t old = events->size();
      events->resize(old + (hi - lo));
      Event* out = events->data() + old;
      for (int64_t i = lo; i < hi; ++i) {
        const bool outside = bx_[i] >= geometry_.width || by_[i] >= geometry_.height;
        if (outside || (bp_[i] != 0 && bp_[i] != 1)) {
          if (b + i >= defects_counted_to_)
            ++(outside ? defects_.outside_sensor : defects_.bad_polarity);
          continue;
        }
        out->t_us = bt_[i];
        out->x = bx_[i];
        out->y = by_[i];
        out->p = bp_[i];
        ++out;
      }
      events->resize(out - events->data());
      defects_counted_to_ = std::max(defects_counted_to_, b + hi);
    }
  }

  EventDefects Defects() const override { return defects_; }

  std::vector<Trigger> Triggers() override {
    std::vector<Trigger> out;
    const std::string g = JoinPath(group_, "ext_trigger");
    if (H5Lexists(file_.get(), g.c_str(), H5P_DEFAULT) <= 0) return out;
    ColumnInfo t = OpenColumnAt(JoinPath(g, "t"), 8, true);
    ColumnInfo p = OpenColumnAt(JoinPath(g, "p"), 8, true);
    ColumnInfo id = OpenColumnAt(JoinPath(g, "id"), 8, true);
    if (p.length != t.length || id.length != t.length)
      throw Error("ext_trigger datasets differ in length", path_, g);
    const int64_t n = t.length;
    std::vector<int64_t> vt(n);
    std::vector<int8_t> vp(n);
    std::vector<int16_t> vid(n);
    if (n > 0) {
      ReadRange(&t, 0, n, H5T_NATIVE_INT64, vt.data());
      ReadRange(&p, 0, n, H5T_NATIVE_INT8, vp.data());
      ReadRange(&id, 0, n, H5T_NATIVE_INT16, vid.data());
    }
    out.resize(n);
    for (int64_t i = 0; i < n; ++i) {
      out[i].t_us = vt[i];
      out[i].value = vp[i];
      out[i].id = vid[i];
    }
    // The interface promises time order; files may store them otherwise.
    std::stable_sort(out.begin(), out.end(),
                     [](const Trigger& a, const Trigger& b) { return a.t_us < b.t_us; });
    return out;
  }

 private:
  // Fast path for gzip(+shuffle) and LZF(+shuffle) chunks: read the stored
  // bytes with H5Dread_chunk and decode them here (libdeflate is 2-3x faster
  // than the zlib inside HDF5's deflate filter; LZF skips HDF5's filter
  // buffers and copies), keeping the last decoded chunk.
  struct FastChunks {
    enum class Codec { kDeflate, kLzf };
    bool enabled = false;
    int shuffle_index = -1;  // position in the filter pipeline, -1 = absent
    int codec_index = -1;    // position of the decompressor
    Codec codec = Codec::kDeflate;
    hsize_t chunk_elems = 0;
    size_t elem_size = 0;
    hid_t native_type = -1;  // memory type equal to the file type
    int64_t cached_chunk = -1;
    std::vector<uint8_t> raw, inflated, decoded;
  };
  struct ColumnInfo {
    H5Id dset;
    hsize_t length = 0;
    std::string name;
    FastChunks fast;
    hsize_t chunk_elems = 0;  // 0: not chunked
    size_t elem_size = 0;
  };

  static int64_t FloorDiv(int64_t a, int64_t b) {
    int64_t q = a / b;
    if ((a % b != 0) && ((a < 0) != (b < 0))) --q;
    return q;
  }

  // Index of the first event with t >= k ms; N beyond the map (an upper
  // bound for window ends).
  int64_t MsIndex(int64_t k) const {
    if (k <= 0) return 0;
    if (k >= static_cast<int64_t>(ms_map_.size())) return num_events_;
    return static_cast<int64_t>(ms_map_[k]);
  }
  // A lower bound of that index for window starts. M3ED's own files map only
  // k < floor(t_last / 1 ms), so the events after the last mapped
  // millisecond start at or after ms_map_idx's last entry, not at N.
  int64_t MsIndexLowerBound(int64_t k) const {
    if (k >= static_cast<int64_t>(ms_map_.size()) && !ms_map_.empty())
      return static_cast<int64_t>(ms_map_.back());
    return MsIndex(k);
  }

  ColumnInfo OpenColumn(const std::string& name, size_t max_size, bool allow_signed) {
    return OpenColumnAt(JoinPath(group_, name), max_size, allow_signed);
  }

  ColumnInfo OpenColumnAt(const std::string& full, size_t max_size, bool allow_signed) {
    if (H5Lexists(file_.get(), full.c_str(), H5P_DEFAULT) <= 0)
      throw Error("missing dataset " + full, path_, full);
    ColumnInfo c;
    c.name = full;
    c.dset = H5Id(H5Dopen2(file_.get(), full.c_str(), H5P_DEFAULT), H5Dclose);
    if (!c.dset.valid()) throw Error("cannot open dataset " + full, path_, full);
    {
      // Unfiltered chunks are read straight from the file (a chunk cache
      // only adds copies, and thrashes once the column outgrows it);
      // filtered ones that HDF5 decodes get a 16 MiB cache so sequential
      // windows decompress each chunk once.
      H5Id dcpl0(H5Dget_create_plist(c.dset.get()), H5Pclose);
      const bool filtered = H5Pget_nfilters(dcpl0.get()) > 0;
      H5Id dapl(H5Pcreate(H5P_DATASET_ACCESS), H5Pclose);
      H5Pset_chunk_cache(dapl.get(), 521, filtered ? (16u << 20) : 0, 1.0);
      c.dset = H5Id(H5Dopen2(file_.get(), full.c_str(), dapl.get()), H5Dclose);
      if (!c.dset.valid()) throw Error("cannot open dataset " + full, path_, full);
    }
    H5Id type(H5Dget_type(c.dset.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_INTEGER)
      throw Error("dataset " + full + " must hold integers", path_, full);
    const size_t size = H5Tget_size(type.get());
    if (size > max_size)
      throw Error(Str() << "dataset " << full << " has " << size * 8
                        << "-bit integers, expected at most " << max_size * 8,
                  path_, full);
    (void)allow_signed;
    H5Id space(H5Dget_space(c.dset.get()), H5Sclose);
    if (H5Sget_simple_extent_ndims(space.get()) != 1)
      throw Error("dataset " + full + " must be one-dimensional", path_, full);
    H5Sget_simple_extent_dims(space.get(), &c.length, nullptr);
    // A length the stored bytes cannot hold (chunks never written, which
    // HDF5 reads as fill values) is a corrupt file, and reading it would
    // allocate the declared size. 4096:1 is beyond any gzip/LZF ratio.
    const double stored = static_cast<double>(H5Dget_storage_size(c.dset.get()));
    if (static_cast<double>(c.length) * size > 4096.0 * stored + (1 << 20))
      throw Error(Str() << "dataset " << full << " declares " << c.length
                        << " values but stores only " << static_cast<uint64_t>(stored)
                        << " bytes (corrupt file?)",
                  path_, full);
    // Every filter in the pipeline must be available to decode the data.
    H5Id dcpl(H5Dget_create_plist(c.dset.get()), H5Pclose);
    hdf5::CheckFiltersAvailable(dcpl.get(), path_, full);
    c.elem_size = size;
    hsize_t chunk = 0;
    if (H5Pget_layout(dcpl.get()) == H5D_CHUNKED && H5Pget_chunk(dcpl.get(), 1, &chunk) == 1)
      c.chunk_elems = chunk;
    DetectFastPath(&c, type.get(), dcpl.get());
    return c;
  }

  void DetectFastPath(ColumnInfo* c, hid_t file_type, hid_t dcpl) {
    FastChunks& f = c->fast;
    if (H5Pget_layout(dcpl) != H5D_CHUNKED) return;
    hsize_t chunk = 0;
    if (H5Pget_chunk(dcpl, 1, &chunk) != 1 || chunk == 0) return;
    const int nf = H5Pget_nfilters(dcpl);
    for (int i = 0; i < nf; ++i) {
      unsigned flags = 0, config = 0;
      size_t nelem = 0;
      const H5Z_filter_t id = H5Pget_filter2(dcpl, i, &flags, &nelem, nullptr, 0, nullptr, &config);
      if (id == H5Z_FILTER_SHUFFLE && f.codec_index < 0 && f.shuffle_index < 0) {
        f.shuffle_index = i;
      } else if ((id == H5Z_FILTER_DEFLATE || id == kLzfFilterId) && f.codec_index < 0) {
        f.codec_index = i;
        f.codec = id == H5Z_FILTER_DEFLATE ? FastChunks::Codec::kDeflate : FastChunks::Codec::kLzf;
      } else {
        return;  // other filters or orders: leave it to HDF5
      }
    }
    if (f.codec_index < 0) return;  // uncompressed: HDF5 is fast already
    for (hid_t native : {H5T_NATIVE_UINT16, H5T_NATIVE_INT16, H5T_NATIVE_INT64, H5T_NATIVE_UINT64,
                         H5T_NATIVE_INT8, H5T_NATIVE_UINT8}) {
      if (H5Tequal(file_type, native) > 0) f.native_type = native;
    }
    if (f.native_type < 0) return;
    f.elem_size = H5Tget_size(file_type);
    f.chunk_elems = chunk;
    f.enabled = true;
  }

  template <size_t kSize>
  static void Unshuffle(const uint8_t* in, size_t n, uint8_t* out) {
    for (size_t i = 0; i < n; ++i)
      for (size_t k = 0; k < kSize; ++k) out[i * kSize + k] = in[k * n + i];
  }

  // Decoded bytes of chunk `ci`, or nullptr when the fast path cannot read it
  // (the caller falls back to H5Dread).
  const uint8_t* DecodeChunk(ColumnInfo* c, int64_t ci) {
    FastChunks& f = c->fast;
    if (f.cached_chunk == ci) return f.decoded.data();
    const hsize_t offset[1] = {static_cast<hsize_t>(ci) * f.chunk_elems};
    hsize_t nbytes = 0;
    if (H5Dget_chunk_storage_size(c->dset.get(), offset, &nbytes) < 0 || nbytes == 0)
      return nullptr;
    // A stored chunk cannot be larger than the file (a corrupt chunk index
    // claimed 1.9 GB in a 60 kB file: found by fuzzing).
    if (nbytes > FileBytes())
      throw Error(Str() << "chunk " << ci << " of " << c->name << " claims " << nbytes
                        << " stored bytes, more than the file holds (corrupt file)",
                  path_, c->name);
    f.raw.resize(nbytes);
    uint32_t mask = 0;
    if (H5Dread_chunk(c->dset.get(), H5P_DEFAULT, offset, &mask, f.raw.data()) < 0) return nullptr;
    const size_t out_bytes = f.chunk_elems * f.elem_size;
    const uint8_t* src = f.raw.data();
    size_t src_bytes = nbytes;
    if (!(mask & (1u << f.codec_index)) && f.codec == FastChunks::Codec::kLzf) {
      f.inflated.resize(out_bytes);
      if (!LzfDecompressChunk(src, src_bytes, f.inflated.data(), out_bytes)) return nullptr;
      src = f.inflated.data();
      src_bytes = out_bytes;
    } else if (!(mask & (1u << f.codec_index))) {
      if (!inflater_) inflater_.reset(libdeflate_alloc_decompressor());
      if (!inflater_) return nullptr;
      f.inflated.resize(out_bytes);
      size_t actual = 0;
      if (libdeflate_zlib_decompress(inflater_.get(), src, src_bytes, f.inflated.data(), out_bytes,
                                     &actual) != LIBDEFLATE_SUCCESS ||
          actual != out_bytes)
        return nullptr;
      src = f.inflated.data();
      src_bytes = actual;
    }
    if (src_bytes != out_bytes) return nullptr;
    f.decoded.resize(out_bytes);
    if (f.shuffle_index >= 0 && !(mask & (1u << f.shuffle_index)) && f.elem_size > 1) {
      switch (f.elem_size) {
        case 2:
          Unshuffle<2>(src, f.chunk_elems, f.decoded.data());
          break;
        case 8:
          Unshuffle<8>(src, f.chunk_elems, f.decoded.data());
          break;
        default:
          return nullptr;
      }
    } else {
      std::memcpy(f.decoded.data(), src, out_bytes);
    }
    f.cached_chunk = ci;
    return f.decoded.data();
  }

  bool ReadRangeFast(ColumnInfo* c, int64_t start, int64_t n, hid_t mem_type, void* out) {
    FastChunks& f = c->fast;
    if (!f.enabled || H5Tequal(mem_type, f.native_type) <= 0) return false;
    uint8_t* o = static_cast<uint8_t*>(out);
    const int64_t ce = static_cast<int64_t>(f.chunk_elems);
    const int64_t end = start + n;
    for (int64_t i = start; i < end;) {
      const int64_t ci = i / ce;
      const uint8_t* chunk = DecodeChunk(c, ci);
      if (!chunk) {
        f.enabled = false;  // let HDF5 handle this dataset from now on
        LogDebug("events_h5", "fast chunk path disabled for " + c->name);
        return false;
      }
      const int64_t c0 = ci * ce;
      const int64_t a = i - c0;
      const int64_t b = std::min(end - c0, ce);
      std::memcpy(o + (i - start) * f.elem_size, chunk + a * f.elem_size, (b - a) * f.elem_size);
      i = c0 + b;
    }
    return true;
  }

  void ReadRange(ColumnInfo* c, int64_t start, int64_t n, hid_t mem_type, void* out) {
    if (n > 0 && ReadRangeFast(c, start, n, mem_type, out)) return;
    // A corrupt chunk would make H5Dread read past its buffer (fuzzing).
    if (n > 0)
      hdf5::CheckStoredChunkSizes(c->dset.get(), {static_cast<hsize_t>(start)},
                                  {static_cast<hsize_t>(n)}, path_, c->name);
    H5Id fspace(H5Dget_space(c->dset.get()), H5Sclose);
    const hsize_t s[1] = {static_cast<hsize_t>(start)};
    const hsize_t cnt[1] = {static_cast<hsize_t>(n)};
    Check(H5Sselect_hyperslab(fspace.get(), H5S_SELECT_SET, s, nullptr, cnt, nullptr),
          "cannot select hyperslab", path_, c->name);
    H5Id mspace(H5Screate_simple(1, cnt, nullptr), H5Sclose);
    if (H5Dread(c->dset.get(), mem_type, mspace.get(), fspace.get(), H5P_DEFAULT, out) < 0)
      throw Error("cannot read dataset (corrupt file or unavailable filter)", path_, c->name);
  }

  void ReadMsMap() {
    ColumnInfo m = OpenColumn("ms_map_idx", 8, true);
    // One entry per millisecond up to t_last (M3ED: floor(t_last / 1 ms));
    // a longer map is corrupt, and would be loaded whole (8 bytes a ms).
    const uint64_t max_entries = num_events_ > 0 && t_last_ >= 0 ? uint64_t(t_last_ / 1000) + 2 : 2;
    if (m.length > max_entries)
      throw Error(Str() << "ms_map_idx has " << m.length << " entries but the events end at t = "
                        << t_last_ << " us (expected at most " << max_entries << ")",
                  path_, m.name);
    ms_map_.resize(m.length);
    if (m.length > 0) ReadRange(&m, 0, m.length, H5T_NATIVE_UINT64, ms_map_.data());
    for (size_t k = 0; k < ms_map_.size(); ++k) {
      if (k > 0 && ms_map_[k] < ms_map_[k - 1])
        throw Error(Str() << "ms_map_idx is not monotonic at entry " << k << " (" << ms_map_[k]
                          << " < " << ms_map_[k - 1] << ")",
                    path_, m.name);
      if (ms_map_[k] > static_cast<uint64_t>(num_events_))
        throw Error(Str() << "ms_map_idx[" << k << "] = " << ms_map_[k]
                          << " exceeds the event count " << num_events_,
                    path_, m.name);
    }
  }

  bool ReadIntAttr(hid_t obj, const char* name, int* value) {
    if (H5Aexists(obj, name) <= 0) return false;
    H5Id attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    if (!attr.valid()) return false;
    H5Id space(H5Aget_space(attr.get()), H5Sclose);
    if (H5Sget_simple_extent_npoints(space.get()) != 1) return false;
    H5Id type(H5Aget_type(attr.get()), H5Tclose);
    if (H5Tget_class(type.get()) != H5T_INTEGER) return false;
    return H5Aread(attr.get(), H5T_NATIVE_INT, value) >= 0;
  }

  void ReadGeometry() {
    H5Id group(H5Gopen2(file_.get(), group_.c_str(), H5P_DEFAULT), H5Gclose);
    int w = 0, h = 0;
    if (group.valid() && ReadIntAttr(group.get(), "width", &w) &&
        ReadIntAttr(group.get(), "height", &h) && w > 0 && h > 0) {
      geometry_ = {w, h};
      return;
    }
    // M3ED: calib/resolution = [width, height].
    const std::string res = JoinPath(group_, "calib/resolution");
    if (H5Lexists(file_.get(), JoinPath(group_, "calib").c_str(), H5P_DEFAULT) > 0 &&
        H5Lexists(file_.get(), res.c_str(), H5P_DEFAULT) > 0) {
      H5Id d(H5Dopen2(file_.get(), res.c_str(), H5P_DEFAULT), H5Dclose);
      H5Id space(H5Dget_space(d.get()), H5Sclose);
      if (d.valid() && H5Sget_simple_extent_npoints(space.get()) == 2) {
        int wh[2] = {0, 0};
        if (H5Dread(d.get(), H5T_NATIVE_INT, H5S_ALL, H5S_ALL, H5P_DEFAULT, wh) >= 0 && wh[0] > 0 &&
            wh[1] > 0) {
          geometry_ = {wh[0], wh[1]};
          return;
        }
      }
    }
    // Fall back to the largest coordinates (streamed scan).
    LogWarning("events_h5",
               "no width/height attributes in " + path_ + ": scanning x, y for the sensor size");
    int max_x = -1, max_y = -1;
    constexpr int64_t kBlock = 1 << 20;
    std::vector<uint16_t> buf;
    for (int64_t b = 0; b < num_events_; b += kBlock) {
      ThrowIfCancelled();  // a whole recording: minutes for billions of events
      const int64_t n = std::min(kBlock, num_events_ - b);
      buf.resize(n);
      ReadRange(&x_, b, n, H5T_NATIVE_UINT16, buf.data());
      for (uint16_t v : buf) max_x = std::max<int>(max_x, v);
      ReadRange(&y_, b, n, H5T_NATIVE_UINT16, buf.data());
      for (uint16_t v : buf) max_y = std::max<int>(max_y, v);
    }
    geometry_ = {max_x + 1, max_y + 1};
  }

  uint64_t FileBytes() {
    if (file_bytes_ == 0) {
      std::error_code ec;
      const auto n = std::filesystem::file_size(path_, ec);
      file_bytes_ = ec ? std::numeric_limits<uint64_t>::max() : static_cast<uint64_t>(n);
    }
    return file_bytes_;
  }

  std::string path_, group_;
  uint64_t file_bytes_ = 0;
  H5Id file_;
  ColumnInfo x_, y_, t_, p_;
  std::vector<uint64_t> ms_map_;
  int64_t num_events_ = 0;
  int64_t t_first_ = 0, t_last_ = 0;
  int64_t last_read_t_ = 0;
  EventGeometry geometry_;
  EventDefects defects_;
  int64_t defects_counted_to_ = 0;  // events before this index are counted
  std::vector<uint16_t> bx_, by_;
  std::vector<int64_t> bt_;
  std::vector<int8_t> bp_;
  struct InflaterDeleter {
    void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
  };
  std::unique_ptr<libdeflate_decompressor, InflaterDeleter> inflater_;
};

}  // namespace

std::unique_ptr<EventReader> OpenEventsH5(const std::string& path, const std::string& group) {
  return std::make_unique<EventsH5Reader>(path, group);
}

}  // namespace evortho
