// Small HDF5 C API helpers shared by the HDF5 readers/writers of io/
// (events_h5.cc, m3ed.cc, tests). Internal to io/: include it from .cc files
// only, public headers stay free of HDF5 types.
#pragma once

#include <hdf5.h>

#include <string>
#include <vector>

namespace evortho::hdf5 {

// Owning HDF5 identifier; closes with the matching H5?close.
class H5Id {
 public:
  using Closer = herr_t (*)(hid_t);
  H5Id() = default;
  H5Id(hid_t id, Closer closer) : id_(id), closer_(closer) {}
  ~H5Id() { Reset(); }
  H5Id(H5Id&& o) noexcept : id_(o.id_), closer_(o.closer_) { o.id_ = -1; }
  H5Id& operator=(H5Id&& o) noexcept {
    if (this != &o) {
      Reset();
      id_ = o.id_;
      closer_ = o.closer_;
      o.id_ = -1;
    }
    return *this;
  }
  H5Id(const H5Id&) = delete;
  H5Id& operator=(const H5Id&) = delete;
  void Reset() {
    if (id_ >= 0 && closer_) closer_(id_);
    id_ = -1;
  }
  hid_t get() const { return id_; }
  bool valid() const { return id_ >= 0; }

 private:
  hid_t id_ = -1;
  Closer closer_ = nullptr;
};

// Turns off HDF5's printing of its error stack (errors are reported through
// evortho::Error instead) and registers the LZF filter. Call before any
// file is opened or created.
void PrepareHdf5();

// Human name of a filter id ("gzip/deflate", "LZF", "Zstandard", ...).
const char* FilterName(H5Z_filter_t id);

// Throws evortho::Error naming `file` and `dataset` when a filter of the
// dataset's pipeline cannot run here (missing plugin), e.g.
// "dataset /x is compressed with the HDF5 Zstandard filter (id 32015) which is
// not available here; ...".
void CheckFiltersAvailable(hid_t dcpl, const std::string& file, const std::string& dataset);

// The filter pipeline as text: "lzf", "shuffle+gzip", "" when none.
std::string FilterPipeline(hid_t dcpl);

// True when every component of the absolute `path` exists (H5Lexists alone
// fails on a missing intermediate group).
bool PathExists(hid_t file, const std::string& path);

// libhdf5 1.10 copies a chunk stored with its size-changing filters skipped
// (filter mask) at the size the chunk should have, whatever size was stored,
// so a corrupt chunk makes H5Dread read past its buffer (found by fuzzing).
// Throws evortho::Error naming `file` and `dataset` when a chunk that meets
// the hyperslab start/count (one entry per dimension) is stored at another
// size. Contiguous and compact datasets pass.
void CheckStoredChunkSizes(hid_t dset, const std::vector<hsize_t>& start,
                           const std::vector<hsize_t>& count, const std::string& file,
                           const std::string& dataset);

// Shape of a dataset (empty for a scalar).
std::vector<hsize_t> Dims(hid_t dset);

// Short type name: "u8", "i64", "f64", "str", "compound", ...
std::string TypeName(hid_t type);

}  // namespace evortho::hdf5
