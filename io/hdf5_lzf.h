// LZF compression for HDF5 (filter id 32000), registered in this process so
// that M3ED recordings (written by h5py with compression="lzf") read without
// HDF5_PLUGIN_PATH or Debian's hdf5-plugin-lzf (which fails to load on its
// own: undefined symbol lzf_decompress).
//
// Chunk convention, as h5py's lzf_filter.c (revision 4) defines it:
//  - cd_values[0] = filter revision (4), cd_values[1] = LZF API version
//    (0x0105), cd_values[2] = uncompressed chunk size in bytes (set when the
//    dataset is created; 0 or absent in very old files);
//  - a stored chunk is the raw lzf_compress() output, no header;
//  - compression that does not shrink the chunk fails, and since the filter
//    is optional HDF5 then stores that chunk uncompressed (filter-mask bit).
// The compressor here is liblzf (Marc Lehmann), the same codec h5py embeds.
#pragma once

#include <cstddef>

namespace evortho {

// HDF5 filter id of LZF (registered with The HDF Group by h5py).
constexpr int kLzfFilterId = 32000;

// Registers the LZF encoder and decoder with the HDF5 library, once per
// process (thread-safe; later calls are free). Every evortho HDF5 reader and
// writer calls it before opening a file. Throws evortho::Error when HDF5
// refuses the registration.
void EnsureLzfFilterRegistered();

// Decodes one raw LZF chunk into exactly `out_size` bytes (the direct-chunk
// read path). False when the data is corrupt or decodes to another size.
bool LzfDecompressChunk(const void* in, size_t in_size, void* out, size_t out_size);

}  // namespace evortho
