#include "io/hdf5_lzf.h"

#include <hdf5.h>
#include <lzf.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <mutex>

#include "core/error.h"

namespace evortho {
namespace {

// h5py's filter revision stored in cd_values[0]; readers do not depend on it.
constexpr unsigned kLzfFilterRevision = 4;
// Largest buffer the decoder grows to when cd_values[2] is missing (HDF5
// chunks are limited to 4 GiB; real M3ED chunks are <= 10 MB).
constexpr size_t kMaxDecodedBytes = size_t{1} << 32;

// set_local callback: records revision, API version and the chunk size in
// bytes (cd_values[0..2]) when a dataset is created, keeping extra slots.
herr_t LzfSetLocal(hid_t dcpl, hid_t type, hid_t /*space*/) {
  unsigned flags = 0;
  size_t nelements = 8;
  unsigned values[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  if (H5Pget_filter_by_id2(dcpl, kLzfFilterId, &flags, &nelements, values, 0, nullptr, nullptr) < 0)
    return -1;
  if (nelements < 3) nelements = 3;
  if (nelements > 8) nelements = 8;
  if (values[0] == 0) values[0] = kLzfFilterRevision;
  if (values[1] == 0) values[1] = LZF_VERSION;
  hsize_t chunk[32];
  const int ndims = H5Pget_chunk(dcpl, 32, chunk);
  if (ndims < 0) return -1;
  size_t bytes = H5Tget_size(type);
  if (bytes == 0) return -1;
  for (int i = 0; i < ndims; ++i) bytes *= chunk[i];
  // cd_values are 32-bit: a chunk of 4 GiB or more cannot be recorded (HDF5
  // rejects such chunks anyway); 0 makes the decoder guess and grow.
  values[2] = bytes <= 0xFFFFFFFFu ? static_cast<unsigned>(bytes) : 0;
  return H5Pmodify_filter(dcpl, kLzfFilterId, flags, nelements, values);
}

// Replaces *buf (of *buf_size bytes) by a new HDF5-allocated buffer.
size_t ReplaceBuffer(void* out, size_t out_size, size_t result, void** buf, size_t* buf_size) {
  H5free_memory(*buf);
  *buf = out;
  *buf_size = out_size;
  return result;
}

// The filter function: compresses (forward) or decompresses (H5Z_FLAG_REVERSE)
// `nbytes` of *buf; returns the new data size, 0 on failure.
size_t LzfFilter(unsigned flags, size_t cd_nelmts, const unsigned cd_values[], size_t nbytes,
                 size_t* buf_size, void** buf) {
  if (!(flags & H5Z_FLAG_REVERSE)) {
    // Output no larger than the input: a chunk that does not shrink fails
    // here and HDF5 stores it unfiltered (the filter is optional).
    if (nbytes == 0 || nbytes > 0xFFFFFFFFu) return 0;
    void* out = H5allocate_memory(nbytes, false);
    if (!out) return 0;
    const unsigned n =
        lzf_compress(*buf, static_cast<unsigned>(nbytes), out, static_cast<unsigned>(nbytes));
    if (n == 0) {
      H5free_memory(out);
      return 0;
    }
    return ReplaceBuffer(out, nbytes, n, buf, buf_size);
  }
  if (nbytes > 0xFFFFFFFFu) return 0;
  size_t out_size = (cd_nelmts >= 3 && cd_values[2] != 0) ? cd_values[2] : *buf_size;
  if (out_size == 0) out_size = 1;
  while (out_size <= kMaxDecodedBytes) {
    void* out = H5allocate_memory(out_size, false);
    if (!out) return 0;
    errno = 0;
    const unsigned n =
        lzf_decompress(*buf, static_cast<unsigned>(nbytes), out,
                       static_cast<unsigned>(std::min<size_t>(out_size, 0xFFFFFFFFu)));
    if (n != 0) return ReplaceBuffer(out, out_size, n, buf, buf_size);
    H5free_memory(out);
    if (errno != E2BIG) return 0;  // EINVAL: corrupt data
    out_size *= 2;                 // size unknown (old files): grow
  }
  return 0;
}

}  // namespace

void EnsureLzfFilterRegistered() {
  static std::once_flag once;
  static herr_t status = 0;
  std::call_once(once, [] {
    H5Z_class2_t lzf_class;
    std::memset(&lzf_class, 0, sizeof(lzf_class));
    lzf_class.version = H5Z_CLASS_T_VERS;
    lzf_class.id = static_cast<H5Z_filter_t>(kLzfFilterId);
    lzf_class.encoder_present = 1;
    lzf_class.decoder_present = 1;
    lzf_class.name = "lzf";
    lzf_class.can_apply = nullptr;
    lzf_class.set_local = LzfSetLocal;
    lzf_class.filter = LzfFilter;
    // H5Zregister copies the class and replaces any earlier registration of
    // the id (e.g. a plugin), so no availability probe (which would try to
    // dlopen the broken system plugin) is needed.
    status = H5Zregister(&lzf_class);
  });
  if (status < 0) throw Error("HDF5 refused to register the LZF filter (id 32000)");
}

bool LzfDecompressChunk(const void* in, size_t in_size, void* out, size_t out_size) {
  if (in_size > 0xFFFFFFFFu || out_size > 0xFFFFFFFFu) return false;
  if (out_size == 0) return in_size == 0;
  const unsigned n =
      lzf_decompress(in, static_cast<unsigned>(in_size), out, static_cast<unsigned>(out_size));
  return n == out_size;
}

}  // namespace evortho
