#include "io/hdf5_util_internal.h"

#include "core/error.h"
#include "core/logging.h"
#include "io/hdf5_lzf.h"

namespace evortho::hdf5 {

void PrepareHdf5() {
  static const bool done = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)done;
  EnsureLzfFilterRegistered();
}

const char* FilterName(H5Z_filter_t id) {
  switch (id) {
    case H5Z_FILTER_DEFLATE:
      return "gzip/deflate";
    case H5Z_FILTER_SHUFFLE:
      return "shuffle";
    case H5Z_FILTER_FLETCHER32:
      return "fletcher32";
    case H5Z_FILTER_SZIP:
      return "szip";
    case H5Z_FILTER_NBIT:
      return "nbit";
    case H5Z_FILTER_SCALEOFFSET:
      return "scaleoffset";
    case 32000:
      return "LZF";
    case 32001:
      return "Blosc";
    case 32004:
      return "LZ4";
    case 32008:
      return "bitshuffle";
    case 32015:
      return "Zstandard";
    default:
      return "unknown";
  }
}

void CheckFiltersAvailable(hid_t dcpl, const std::string& file, const std::string& dataset) {
  const int nf = H5Pget_nfilters(dcpl);
  for (int i = 0; i < nf; ++i) {
    unsigned flags = 0, config = 0;
    size_t nelem = 0;
    char name[256] = {};
    const H5Z_filter_t id =
        H5Pget_filter2(dcpl, i, &flags, &nelem, nullptr, sizeof(name), name, &config);
    if (id < 0 || H5Zfilter_avail(id) > 0) continue;
    const std::string known = FilterName(id);
    const std::string stored = name[0] ? std::string(name) : known;
    throw Error(Str() << "dataset " << dataset << " is compressed with the HDF5 " << known
                      << " filter (id " << id << (stored != known ? ", '" + stored + "'" : "")
                      << ") which is not available here; install the filter "
                         "plugin (HDF5_PLUGIN_PATH) or re-encode with gzip, "
                         "e.g. h5repack -f GZIP=1",
                file, dataset);
  }
}

std::string FilterPipeline(hid_t dcpl) {
  std::string out;
  const int nf = H5Pget_nfilters(dcpl);
  for (int i = 0; i < nf; ++i) {
    unsigned flags = 0, config = 0;
    size_t nelem = 0;
    const H5Z_filter_t id = H5Pget_filter2(dcpl, i, &flags, &nelem, nullptr, 0, nullptr, &config);
    if (!out.empty()) out += "+";
    switch (id) {
      case H5Z_FILTER_DEFLATE:
        out += "gzip";
        break;
      case H5Z_FILTER_SHUFFLE:
        out += "shuffle";
        break;
      case 32000:
        out += "lzf";
        break;
      default:
        out += (Str() << FilterName(id) << "(" << id << ")").str();
    }
  }
  return out;
}

bool PathExists(hid_t file, const std::string& path) {
  if (path.empty() || path[0] != '/') return false;
  size_t pos = 0;
  while (pos < path.size()) {
    size_t next = path.find('/', pos + 1);
    if (next == std::string::npos) next = path.size();
    const std::string prefix = path.substr(0, next);
    if (prefix.size() > 1 && H5Lexists(file, prefix.c_str(), H5P_DEFAULT) <= 0) return false;
    pos = next;
  }
  return true;
}

std::vector<hsize_t> Dims(hid_t dset) {
  H5Id space(H5Dget_space(dset), H5Sclose);
  if (!space.valid()) return {};
  const int nd = H5Sget_simple_extent_ndims(space.get());
  if (nd <= 0) return {};
  std::vector<hsize_t> dims(nd);
  H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
  return dims;
}

std::string TypeName(hid_t type) {
  const size_t size = H5Tget_size(type);
  switch (H5Tget_class(type)) {
    case H5T_INTEGER:
      return Str() << (H5Tget_sign(type) == H5T_SGN_NONE ? "u" : "i") << size * 8;
    case H5T_FLOAT:
      return Str() << "f" << size * 8;
    case H5T_STRING:
      return "str";
    case H5T_COMPOUND:
      return "compound";
    case H5T_ENUM:
      return "enum";
    default:
      return "other";
  }
}

void CheckStoredChunkSizes(hid_t dset, const std::vector<hsize_t>& start,
                           const std::vector<hsize_t>& count, const std::string& file,
                           const std::string& dataset) {
  H5Id dcpl(H5Dget_create_plist(dset), H5Pclose);
  if (!dcpl.valid() || H5Pget_layout(dcpl.get()) != H5D_CHUNKED) return;
  const int rank = H5Pget_chunk(dcpl.get(), 0, nullptr);
  if (rank <= 0 || rank != static_cast<int>(start.size()) || start.size() != count.size()) return;
  std::vector<hsize_t> chunk(rank);
  H5Pget_chunk(dcpl.get(), rank, chunk.data());
  // A chunk larger than a fixed dimension cannot be created by libhdf5; in a
  // corrupt file it makes the filter output and the chunk buffer disagree.
  H5Id space(H5Dget_space(dset), H5Sclose);
  std::vector<hsize_t> dims(rank), max_dims(rank);
  if (!space.valid() ||
      H5Sget_simple_extent_dims(space.get(), dims.data(), max_dims.data()) != rank)
    throw Error("cannot read the shape (corrupt file)", file, dataset);
  for (int d = 0; d < rank; ++d)
    if (max_dims[d] != H5S_UNLIMITED && chunk[d] > max_dims[d])
      throw Error(Str() << "chunk size " << chunk[d] << " in dimension " << d
                        << " exceeds its fixed size " << max_dims[d] << " (corrupt file)",
                  file, dataset);
  H5Id type(H5Dget_type(dset), H5Tclose);
  hsize_t chunk_bytes = type.valid() ? H5Tget_size(type.get()) : 0;
  for (hsize_t c : chunk) chunk_bytes *= c;
  std::vector<bool> size_changing;
  for (int f = 0; f < H5Pget_nfilters(dcpl.get()); ++f) {
    unsigned flags = 0, config = 0, cd[8] = {0};
    size_t n = 8;
    const H5Z_filter_t id = H5Pget_filter2(dcpl.get(), f, &flags, &n, cd, 0, nullptr, &config);
    size_changing.push_back(id != H5Z_FILTER_SHUFFLE);
    // LZF (h5py's filter) records the chunk size it decompresses to (0 = not recorded).
    if (id == kLzfFilterId && n >= 3 && cd[2] != 0 && cd[2] != chunk_bytes)
      throw Error(Str() << "LZF filter decompresses chunks to " << cd[2] << " bytes but a chunk is "
                        << chunk_bytes << " bytes (corrupt file)",
                  file, dataset);
  }
  std::vector<hsize_t> first(rank), last(rank), at(rank);
  for (int d = 0; d < rank; ++d) {
    if (count[d] == 0 || chunk[d] == 0) return;
    first[d] = start[d] / chunk[d];
    last[d] = (start[d] + count[d] - 1) / chunk[d];
  }
  at = first;
  while (true) {
    std::vector<hsize_t> offset(rank);
    for (int d = 0; d < rank; ++d) offset[d] = at[d] * chunk[d];
    unsigned mask = 0;
    haddr_t addr = HADDR_UNDEF;
    hsize_t stored = 0;
    if (H5Dget_chunk_info_by_coord(dset, offset.data(), &mask, &addr, &stored) >= 0 &&
        addr != HADDR_UNDEF) {
      bool raw_size = true;
      for (size_t f = 0; f < size_changing.size(); ++f)
        if (size_changing[f] && !(mask & (1u << f))) raw_size = false;
      if (raw_size && stored != chunk_bytes) {
        hsize_t index = 0;  // row-major over the chunk grid
        for (int e = 0; e < rank; ++e)
          index = index * ((dims[e] + chunk[e] - 1) / chunk[e]) + at[e];
        throw Error(Str() << "chunk " << index << " of " << dataset << " stores " << stored
                          << " bytes, expected " << chunk_bytes << " (corrupt file)",
                    file, dataset);
      }
    }
    int d = rank - 1;
    while (d >= 0 && at[d] == last[d]) at[d--] = 0;
    if (d < 0) break;
    for (int e = d + 1; e < rank; ++e) at[e] = first[e];
    ++at[d];
  }
}

}  // namespace evortho::hdf5
