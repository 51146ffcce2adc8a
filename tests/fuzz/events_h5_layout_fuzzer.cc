// libFuzzer target: the M3ED event layout read by io/events_h5.h, structure-
// aware. The input does not become the file's bytes (the events_h5 target
// does that, and mostly exercises libhdf5's own parser); it chooses, per
// dataset x, y, t, p, ms_map_idx, ext_trigger/t: presence, integer type,
// length (declared lengths up to 2^40 with nothing written), layout
// (contiguous / chunked, chunk size), filters (gzip, shuffle, LZF), values,
// and optionally raw chunk bytes written with H5Dwrite_chunk (so the reader's
// own gzip/LZF/unshuffle fast path meets corrupt chunks), plus the
// width/height attributes. The file is written with the HDF5 API to a temp
// file, then opened as the CLI opens it. Seeds in corpus/events_h5_layout/.
#include <hdf5.h>

#include <cstring>
#include <string>
#include <vector>

#include "io/events_h5.h"
#include "io/hdf5_lzf.h"
#include "tests/fuzz/event_reader_checks.h"

using namespace evortho;

namespace {

// Reads the input front to back; zeros once it runs out.
class Bytes {
 public:
  Bytes(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}
  uint8_t U8() { return p_ < end_ ? *p_++ : 0; }
  uint16_t U16() { return uint16_t(U8() | (U8() << 8)); }
  uint64_t U64() {
    uint64_t v = 0;
    for (int i = 0; i < 8; ++i) v |= uint64_t{U8()} << (8 * i);
    return v;
  }
  std::vector<uint8_t> Take(size_t n) {
    n = std::min<size_t>(n, end_ - p_);
    std::vector<uint8_t> v(p_, p_ + n);
    p_ += n;
    return v;
  }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
};

hid_t IntType(uint8_t k, hid_t usual) {
  static const hid_t types[] = {H5T_STD_U8LE, H5T_STD_I8LE, H5T_STD_U16LE, H5T_STD_I16LE, H5T_STD_I32LE,
                                H5T_STD_U32LE, H5T_STD_I64LE, H5T_STD_U64LE, H5T_IEEE_F32LE, H5T_STD_U16BE};
  return k < 6 ? usual : types[k % 10];  // mostly the type M3ED writes
}

// One dataset, as the input says. `values` are the intended (int64) values.
void WriteColumn(Bytes* in, hid_t group, const char* name, hid_t usual_type, std::vector<int64_t> values) {
  const uint8_t flags = in->U8();
  if ((flags & 0x0F) == 0x0F) return;  // absent
  const hid_t type = IntType(in->U8(), usual_type);
  hsize_t n = values.size();
  const uint8_t len = in->U8();
  if (len >= 250) n = hsize_t{1} << (30 + len % 11);  // declared, never written
  else if (len >= 240) n += len % 3, values.resize(n, 0);
  hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
  const bool chunked = (flags & 0x30) != 0 || n > (1u << 20);
  hsize_t chunk = 1 + in->U8() % 64;
  if (chunked) {
    H5Pset_chunk(dcpl, 1, &chunk);
    if (flags & 0x40) H5Pset_shuffle(dcpl);
    if ((flags & 0x30) == 0x10) H5Pset_deflate(dcpl, 1);
    if ((flags & 0x30) == 0x20) H5Pset_filter(dcpl, kLzfFilterId, H5Z_FLAG_OPTIONAL, 0, nullptr);
  }
  const hsize_t max_dims[1] = {H5S_UNLIMITED};
  hid_t space = H5Screate_simple(1, &n, chunked ? max_dims : nullptr);
  hid_t dset = H5Dcreate2(group, name, type, space, H5P_DEFAULT, dcpl, H5P_DEFAULT);
  if (dset >= 0 && n == values.size() && n > 0) {
    H5Dwrite(dset, H5T_NATIVE_INT64, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data());
    if (chunked && (flags & 0x80)) {  // overwrite one chunk with raw bytes
      const std::vector<uint8_t> raw = in->Take(in->U8());
      const hsize_t offset[1] = {(in->U8() % (n / chunk + 1)) * chunk};
      if (!raw.empty() && offset[0] < n) H5Dwrite_chunk(dset, H5P_DEFAULT, in->U8() % 4, offset, raw.size(), raw.data());
    }
  }
  if (dset >= 0) H5Dclose(dset);
  H5Sclose(space);
  H5Pclose(dcpl);
}

void WriteAttr(Bytes* in, hid_t group, const char* name) {
  if (in->U8() & 1) return;
  const int value = static_cast<int>(in->U16()) - 16;
  hid_t space = H5Screate(H5S_SCALAR);
  hid_t attr = H5Acreate2(group, name, H5T_STD_I32LE, space, H5P_DEFAULT, H5P_DEFAULT);
  if (attr >= 0) H5Awrite(attr, H5T_NATIVE_INT, &value), H5Aclose(attr);
  H5Sclose(space);
}

void WriteFile(const std::string& path, Bytes* in) {
  const int n = in->U8() % 200;
  std::vector<int64_t> x(n), y(n), t(n), p(n);
  int64_t time = in->U16();
  for (int i = 0; i < n; ++i) {
    const uint8_t a = in->U8(), b = in->U8();
    time += (a & 0x80) ? -int64_t(a & 0x7F) : a * 13;  // mostly sorted
    t[i] = time;
    x[i] = b % 40;
    y[i] = (a ^ b) % 30;
    p[i] = (b & 0x40) ? (b >> 7) : 1 + (b % 5);
  }
  std::vector<int64_t> ms;  // the M3ED map, then maybe perturbed
  for (int64_t k = 0; n > 0 && k * 1000 <= t.back() && k < 4000; ++k) {
    int64_t i = 0;
    while (i < n && t[i] < k * 1000) ++i;
    ms.push_back(i);
  }
  if (!ms.empty() && (in->U8() & 3) == 0) ms[in->U8() % ms.size()] += int64_t(in->U8()) - 128;
  hid_t file = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  if (file < 0) fuzz::Fail("cannot create " + path);
  hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
  H5Pset_create_intermediate_group(lcpl, 1);
  hid_t group = H5Gcreate2(file, "/prophesee/left", lcpl, H5P_DEFAULT, H5P_DEFAULT);
  WriteColumn(in, group, "x", H5T_STD_U16LE, x);
  WriteColumn(in, group, "y", H5T_STD_U16LE, y);
  WriteColumn(in, group, "t", H5T_STD_I64LE, t);
  WriteColumn(in, group, "p", H5T_STD_I8LE, p);
  WriteColumn(in, group, "ms_map_idx", H5T_STD_U64LE, ms);
  WriteAttr(in, group, "width");
  WriteAttr(in, group, "height");
  if (in->U8() & 1) {
    hid_t trig = H5Gcreate2(group, "ext_trigger", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    const int m = in->U8() % 8;
    std::vector<int64_t> tt(m), tp(m), ti(m);
    for (int i = 0; i < m; ++i) tt[i] = int64_t(in->U16()) * 7, tp[i] = in->U8() % 3, ti[i] = in->U8() % 4;
    WriteColumn(in, trig, "t", H5T_STD_I64LE, tt);
    WriteColumn(in, trig, "p", H5T_STD_I8LE, tp);
    WriteColumn(in, trig, "id", H5T_STD_I16LE, ti);
    H5Gclose(trig);
  }
  H5Gclose(group);
  H5Pclose(lcpl);
  H5Fclose(file);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  fuzz::Init();
  static const bool ready = [] {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    EnsureLzfFilterRegistered();
    return true;
  }();
  (void)ready;
  const std::string path = fuzz::TempDir() + "/layout.h5";
  Bytes in(data, size);
  WriteFile(path, &in);
  fuzz::Expect([&] {
    auto reader = OpenEventsH5(path);
    fuzz::ExerciseEventReader(reader.get());
  });
  return 0;
}
