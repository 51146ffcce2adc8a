#include <gtest/gtest.h>
#include <hdf5.h>

#include <algorithm>
#include <filesystem>
#include <random>

#include "core/error.h"
#include "core/logging.h"
#include "io/event_reader.h"
#include "io/events_h5.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

// Sorted random events with dense bursts, ms-scale gaps and one long gap.
std::vector<Event> MakeEvents(int n, int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> ux(0, width - 1), uy(0, height - 1), up(0, 1), dt(0, 40);
  std::vector<Event> events(n);
  int64_t t = 17;
  for (int i = 0; i < n; ++i) {
    if (i == n / 2) t += 2'500'000;       // 2.5 s silence
    if (i % 997 == 0) t += 3'456;         // a few empty milliseconds
    t += dt(rng) == 0 ? 0 : dt(rng) / 8;  // many equal timestamps
    events[i].t_us = t;
    events[i].x = ux(rng);
    events[i].y = uy(rng);
    events[i].p = up(rng);
  }
  return events;
}

std::vector<Event> BruteWindow(const std::vector<Event>& all, int64_t t0, int64_t t1) {
  std::vector<Event> out;
  for (const Event& e : all)
    if (e.t_us >= t0 && e.t_us < t1) out.push_back(e);
  return out;
}

void ExpectSame(const std::vector<Event>& a, const std::vector<Event>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].t_us, b[i].t_us) << i;
    ASSERT_EQ(a[i].x, b[i].x) << i;
    ASSERT_EQ(a[i].y, b[i].y) << i;
    ASSERT_EQ(a[i].p, b[i].p) << i;
  }
}

template <typename T>
std::vector<T> ReadDataset(const std::string& path, const std::string& name, hid_t mem_type) {
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  EXPECT_GE(f, 0);
  hid_t d = H5Dopen2(f, name.c_str(), H5P_DEFAULT);
  EXPECT_GE(d, 0);
  hid_t s = H5Dget_space(d);
  hsize_t n = 0;
  H5Sget_simple_extent_dims(s, &n, nullptr);
  std::vector<T> v(n);
  if (n) H5Dread(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data());
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
  return v;
}

TEST(EventsH5, RoundTripAndWindows) {
  testing::TempDir dir;
  const std::string path = dir.Join("events.h5");
  const auto events = MakeEvents(50'000, 320, 240, 1);
  EventsH5WriterOptions options;
  options.chunk_events = 4096;  // many chunks, a partial last one
  {
    EventsH5Writer writer(path, {320, 240}, options);
    // Append in uneven pieces to exercise the buffer.
    size_t i = 0, step = 1;
    while (i < events.size()) {
      const size_t n = std::min(step, events.size() - i);
      writer.Append(events.data() + i, n);
      i += n;
      step = step * 3 + 1;
    }
    EXPECT_EQ(writer.num_events(), 50'000);
    writer.Close();
  }
  ASSERT_TRUE(std::filesystem::exists(path));
  auto reader = OpenEventReader(path);
  const EventStreamInfo info = reader->Info();
  EXPECT_EQ(info.format, "hdf5-m3ed");
  EXPECT_EQ(info.geometry.width, 320);
  EXPECT_EQ(info.geometry.height, 240);
  EXPECT_EQ(info.num_events, 50'000);
  EXPECT_EQ(info.t_first_us, events.front().t_us);
  EXPECT_EQ(info.t_last_us, events.back().t_us);

  // Whole file.
  std::vector<Event> all;
  reader->ReadWindow(0, info.t_last_us + 1, &all);
  ExpectSame(all, events);

  // Streaming windows of 5 ms, not aligned to milliseconds, concatenate to
  // the whole stream.
  std::vector<Event> streamed;
  for (int64_t t0 = -333; t0 <= info.t_last_us; t0 += 5'000)
    reader->ReadWindow(t0, t0 + 5'000, &streamed);
  ExpectSame(streamed, BruteWindow(events, -333, info.t_last_us + 1));

  // Random access windows, including ones inside the long gap.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int64_t> ut(-2000, info.t_last_us + 2000), ulen(0, 30'000);
  for (int k = 0; k < 200; ++k) {
    const int64_t t0 = ut(rng), t1 = t0 + ulen(rng);
    std::vector<Event> w;
    reader->ReadWindow(t0, t1, &w);
    ExpectSame(w, BruteWindow(events, t0, t1));
  }
  EXPECT_TRUE(reader->Triggers().empty());
}

// Every writer configuration reads back identically (gzip and LZF with and
// without shuffle go through the direct-chunk path, uncompressed through
// HDF5). Level -1 stands for LZF here.
TEST(EventsH5, RoundTripAllCompressionSettings) {
  testing::TempDir dir;
  const auto events = MakeEvents(30'000, 640, 480, 5);
  for (int level : {0, 1, 6, -1}) {
    for (bool shuffle : {false, true}) {
      EventsH5WriterOptions o;
      if (level < 0)
        o.compression = EventsH5WriterOptions::Compression::kLzf;
      else
        o.gzip_level = level;
      o.shuffle = shuffle;
      o.chunk_events = 1000 + level * 333;
      const std::string path = dir.Join(std::to_string(level) + (shuffle ? "s" : "") + ".h5");
      WriteEventsH5(path, events, {640, 480}, o);
      if (level < 0) {
        // The pipeline holds LZF (optional, as h5py sets it) with h5py's
        // cd_values: revision, API version, chunk bytes.
        hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
        hid_t d = H5Dopen2(f, "/prophesee/left/t", H5P_DEFAULT);
        hid_t dcpl = H5Dget_create_plist(d);
        unsigned flags = 0, cd[8] = {};
        size_t ncd = 8;
        ASSERT_GE(H5Pget_filter_by_id2(dcpl, 32000, &flags, &ncd, cd, 0, nullptr, nullptr), 0);
        EXPECT_TRUE(flags & H5Z_FLAG_OPTIONAL);
        ASSERT_GE(ncd, 3u);
        EXPECT_EQ(cd[2], static_cast<unsigned>(o.chunk_events * 8));
        H5Pclose(dcpl);
        H5Dclose(d);
        H5Fclose(f);
      }
      auto reader = OpenEventReader(path);
      std::vector<Event> streamed;
      for (int64_t t0 = 0; t0 <= events.back().t_us; t0 += 2'345)
        reader->ReadWindow(t0, t0 + 2'345, &streamed);
      ExpectSame(streamed, events);
    }
  }
}

TEST(EventsH5, MsMapInvariantAndDtypes) {
  testing::TempDir dir;
  const std::string path = dir.Join("e.h5");
  const auto events = MakeEvents(20'000, 64, 48, 2);
  WriteEventsH5(path, events, {64, 48});
  const auto t = ReadDataset<int64_t>(path, "/prophesee/left/t", H5T_NATIVE_INT64);
  const auto ms = ReadDataset<uint64_t>(path, "/prophesee/left/ms_map_idx", H5T_NATIVE_UINT64);
  ASSERT_EQ(t.size(), events.size());
  ASSERT_EQ(ms.size(), static_cast<size_t>(events.back().t_us / 1000 + 2));
  for (size_t k = 0; k < ms.size(); ++k) {
    // First event with t >= k ms.
    const auto it = std::lower_bound(t.begin(), t.end(), int64_t(k) * 1000);
    ASSERT_EQ(ms[k], static_cast<uint64_t>(it - t.begin())) << k;
  }
  EXPECT_EQ(ms.back(), events.size());

  // File dtypes as M3ED stores them.
  hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  auto type_of = [&](const char* name) {
    hid_t d = H5Dopen2(f, name, H5P_DEFAULT);
    hid_t ty = H5Dget_type(d);
    const bool u16 = H5Tequal(ty, H5T_STD_U16LE) > 0;
    const bool i64 = H5Tequal(ty, H5T_STD_I64LE) > 0;
    const bool i8 = H5Tequal(ty, H5T_STD_I8LE) > 0;
    const bool u64 = H5Tequal(ty, H5T_STD_U64LE) > 0;
    hid_t dcpl = H5Dget_create_plist(d);
    const bool chunked = H5Pget_layout(dcpl) == H5D_CHUNKED;
    H5Pclose(dcpl);
    H5Tclose(ty);
    H5Dclose(d);
    EXPECT_TRUE(chunked) << name;
    return u16 ? "u16" : i64 ? "i64" : i8 ? "i8" : u64 ? "u64" : "other";
  };
  EXPECT_STREQ(type_of("/prophesee/left/x"), "u16");
  EXPECT_STREQ(type_of("/prophesee/left/y"), "u16");
  EXPECT_STREQ(type_of("/prophesee/left/t"), "i64");
  EXPECT_STREQ(type_of("/prophesee/left/p"), "i8");
  EXPECT_STREQ(type_of("/prophesee/left/ms_map_idx"), "u64");
  H5Fclose(f);
}

// A sink that asks every long loop to stop.
class CancelledSink : public ProgressSink {
 public:
  void Log(LogLevel, const std::string&, const std::string&) override {}
  void Progress(const std::string&, int64_t, int64_t) override {}
  bool IsCancelled() const override { return true; }
};

TEST(EventsH5, LongWindowReadStopsOnCancellation) {
  testing::TempDir dir;
  const std::string path = dir.Join("e.h5");
  const auto events = MakeEvents(20'000, 64, 48, 3);
  WriteEventsH5(path, events, {64, 48});
  auto reader = OpenEventReader(path);
  SetSink(std::make_shared<CancelledSink>());
  std::vector<Event> w;
  EXPECT_THROW(reader->ReadWindow(0, events.back().t_us + 1, &w), Cancelled);
  SetSink(std::make_shared<StderrSink>());
  EXPECT_TRUE(w.empty());
}

TEST(EventsH5, TriggersAndEmptyStream) {
  testing::TempDir dir;
  const std::string path = dir.Join("trig.h5");
  std::vector<Trigger> triggers;
  for (int i = 0; i < 10; ++i) triggers.push_back({i * 20'000, 1, 0});
  WriteEventsH5(path, {}, {1280, 720}, {}, triggers);
  auto reader = OpenEventReader(path);
  EXPECT_EQ(reader->Info().num_events, 0);
  EXPECT_EQ(reader->Info().geometry.width, 1280);
  std::vector<Event> w;
  reader->ReadWindow(0, 1'000'000, &w);
  EXPECT_TRUE(w.empty());
  const auto read = reader->Triggers();
  ASSERT_EQ(read.size(), triggers.size());
  for (size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].t_us, triggers[i].t_us);
    EXPECT_EQ(read[i].value, 1);
  }
}

TEST(EventsH5, WriterRejectsBadInputAndLeavesNoFile) {
  testing::TempDir dir;
  const std::string path = dir.Join("bad.h5");
  {
    EventsH5Writer writer(path, {10, 10});
    std::vector<Event> e = {{100, 1, 1, 1}, {50, 1, 1, 0}};
    EXPECT_THROW(writer.Append(e), Error);
  }
  {
    EventsH5Writer writer(path, {10, 10});
    std::vector<Event> e = {{100, 10, 1, 1}};
    EXPECT_THROW(writer.Append(e), Error);
  }
  {
    EventsH5Writer writer(path, {10, 10});
    std::vector<Event> e = {{-5, 1, 1, 1}};
    EXPECT_THROW(writer.Append(e), Error);
  }
  EXPECT_THROW(EventsH5Writer(path, {0, 10}), Error);
  EXPECT_FALSE(std::filesystem::exists(path));
  // No temporary files left behind.
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
}

// Writes a hand-made file to test the reader's validation.
struct RawFile {
  explicit RawFile(const std::string& path) {
    f = H5Fcreate(path.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
    hid_t lcpl = H5Pcreate(H5P_LINK_CREATE);
    H5Pset_create_intermediate_group(lcpl, 1);
    hid_t g = H5Gcreate2(f, "/prophesee/left", lcpl, H5P_DEFAULT, H5P_DEFAULT);
    H5Gclose(g);
    H5Pclose(lcpl);
  }
  ~RawFile() { H5Fclose(f); }
  void Add(const char* name, hid_t file_type, hid_t mem_type, const void* data, hsize_t n,
           H5Z_filter_t filter = -1) {
    hid_t s = H5Screate_simple(1, &n, nullptr);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    if (filter >= 0) {
      hsize_t chunk = n;
      H5Pset_chunk(dcpl, 1, &chunk);
      H5Pset_filter(dcpl, filter, H5Z_FLAG_OPTIONAL, 0, nullptr);
    }
    hid_t d = H5Dcreate2(f, (std::string("/prophesee/left/") + name).c_str(), file_type, s,
                         H5P_DEFAULT, dcpl, H5P_DEFAULT);
    EXPECT_GE(d, 0) << name;
    H5Dwrite(d, mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data);
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(s);
  }
  hid_t f;
};

void ExpectErrorMentions(const std::string& path, const std::string& words) {
  try {
    OpenEventReader(path);
    ADD_FAILURE() << "no error for " << words;
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
  }
}

TEST(EventsH5, ReaderValidation) {
  testing::TempDir dir;
  const uint16_t x[3] = {1, 2, 3};
  const int64_t t[3] = {10, 1500, 2500};
  const int8_t p[3] = {0, 1, 0};
  const uint64_t ms_ok[4] = {0, 1, 2, 3};
  const uint64_t ms_bad[4] = {0, 2, 1, 3};
  const double tf[3] = {10, 1500, 2500};
  {
    RawFile r(dir.Join("missing.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
  }
  ExpectErrorMentions(dir.Join("missing.h5"), "missing dataset /prophesee/left/ms_map_idx");
  {
    RawFile r(dir.Join("float.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE, tf, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_ok, 4);
  }
  ExpectErrorMentions(dir.Join("float.h5"), "must hold integers");
  {
    RawFile r(dir.Join("nonmono.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_bad, 4);
  }
  ExpectErrorMentions(dir.Join("nonmono.h5"), "not monotonic");
  {
    RawFile r(dir.Join("short.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 2);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_ok, 4);
  }
  ExpectErrorMentions(dir.Join("short.h5"), "differs from x");
  {
    // Zstandard (32015) is a plugin filter that plain libhdf5 lacks (LZF is
    // built in now); as an optional filter it is recorded in the pipeline
    // even though it cannot run.
    RawFile r(dir.Join("zstd.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3, 32015);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_ok, 4);
  }
  // Inconsistent ms_map_idx is detected when a window is read.
  {
    const uint64_t ms_wrong[4] = {0, 2, 2, 3};  // entry 1 should be 1
    RawFile r(dir.Join("wrong.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_wrong, 4);
  }
  auto reader = OpenEventReader(dir.Join("wrong.h5"));
  std::vector<Event> w;
  try {
    reader->ReadWindow(1000, 2000, &w);
    ADD_FAILURE() << "inconsistent ms_map_idx not detected";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("ms_map_idx[1] = 2"), std::string::npos) << e.what();
  }
  if (H5Zfilter_avail(32015) > 0) {
    GTEST_SKIP() << "a Zstandard plugin is installed: cannot test the "
                    "missing-filter error";
  }
  ExpectErrorMentions(dir.Join("zstd.h5"), "Zstandard filter (id 32015)");
}

// Found by fuzzing (tests/fuzz/events_h5_layout_fuzzer.cc).
TEST(EventsH5, CorruptLengthsAreRefusedAndTriggersSorted) {
  testing::TempDir dir;
  const uint16_t x[3] = {1, 2, 3};
  const int64_t t[3] = {10, 1500, 2500};
  const int8_t p[3] = {0, 1, 0};
  const uint64_t ms_ok[4] = {0, 1, 2, 3};
  auto events = [&](RawFile& r) {
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
  };
  {
    // A map longer than t_last allows was loaded whole (2^30 entries: 8 GB).
    const std::vector<uint64_t> ms(10, 3);
    RawFile r(dir.Join("long_map.h5"));
    events(r);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms.data(), ms.size());
  }
  ExpectErrorMentions(dir.Join("long_map.h5"), "ms_map_idx has 10 entries");
  {
    // A declared length with no stored chunks (read as fill values).
    RawFile r(dir.Join("declared.h5"));
    events(r);
    hsize_t n = hsize_t{1} << 28, chunk = 64, unlimited = H5S_UNLIMITED;
    hid_t s = H5Screate_simple(1, &n, &unlimited);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 1, &chunk);
    hid_t d = H5Dcreate2(r.f, "/prophesee/left/ms_map_idx", H5T_STD_U64LE, s, H5P_DEFAULT, dcpl,
                         H5P_DEFAULT);
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(s);
  }
  ExpectErrorMentions(dir.Join("declared.h5"), "declares 268435456 values but stores only 0 bytes");
  {
    // Triggers stored out of order come back in time order.
    RawFile r(dir.Join("triggers.h5"));
    events(r);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_ok, 4);
    H5Gclose(H5Gcreate2(r.f, "/prophesee/left/ext_trigger", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
    const int64_t tt[3] = {900, 100, 500};
    const int8_t tp[3] = {1, 0, 1};
    const int16_t ti[3] = {0, 1, 2};
    r.Add("ext_trigger/t", H5T_STD_I64LE, H5T_NATIVE_INT64, tt, 3);
    r.Add("ext_trigger/p", H5T_STD_I8LE, H5T_NATIVE_INT8, tp, 3);
    r.Add("ext_trigger/id", H5T_STD_I16LE, H5T_NATIVE_INT16, ti, 3);
  }
  {
    // A chunk stored with its gzip filter skipped (filter mask) but shorter
    // than a chunk: libhdf5 1.10 read past its buffer (ASan overflow).
    RawFile r(dir.Join("short_chunk.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 3);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 3);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms_ok, 4);
    hsize_t n = 3;
    hid_t s = H5Screate_simple(1, &n, nullptr);
    hid_t dcpl = H5Pcreate(H5P_DATASET_CREATE);
    H5Pset_chunk(dcpl, 1, &n);
    H5Pset_deflate(dcpl, 1);
    hid_t d =
        H5Dcreate2(r.f, "/prophesee/left/t", H5T_STD_I64LE, s, H5P_DEFAULT, dcpl, H5P_DEFAULT);
    const hsize_t offset[1] = {0};
    const char raw[10] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10};
    EXPECT_GE(
        H5Dwrite_chunk(d, H5P_DEFAULT, /*filter mask: gzip skipped*/ 1, offset, sizeof(raw), raw),
        0);
    H5Dclose(d);
    H5Pclose(dcpl);
    H5Sclose(s);
  }
  ExpectErrorMentions(dir.Join("short_chunk.h5"),
                      "chunk 0 of /prophesee/left/t stores 10 bytes, expected 24");
  const std::vector<Trigger> tr = OpenEventReader(dir.Join("triggers.h5"))->Triggers();
  ASSERT_EQ(tr.size(), 3u);
  EXPECT_EQ(tr[0].t_us, 100);
  EXPECT_EQ(tr[0].id, 1);
  EXPECT_EQ(tr[1].t_us, 500);
  EXPECT_EQ(tr[2].t_us, 900);
}

TEST(EventsH5, InvalidEventsAreCountedAndDropped) {
  testing::TempDir dir;
  // x = 700 beyond a 640-wide sensor, p = 5.
  const uint16_t x[4] = {1, 700, 3, 4};
  const uint16_t y[4] = {1, 2, 3, 4};
  const int64_t t[4] = {10, 1500, 2500, 2600};
  const int8_t p[4] = {0, 1, 5, 1};
  const uint64_t ms[3] = {0, 1, 2};
  {
    RawFile r(dir.Join("bad.h5"));
    r.Add("x", H5T_STD_U16LE, H5T_NATIVE_UINT16, x, 4);
    r.Add("y", H5T_STD_U16LE, H5T_NATIVE_UINT16, y, 4);
    r.Add("t", H5T_STD_I64LE, H5T_NATIVE_INT64, t, 4);
    r.Add("p", H5T_STD_I8LE, H5T_NATIVE_INT8, p, 4);
    r.Add("ms_map_idx", H5T_STD_U64LE, H5T_NATIVE_UINT64, ms, 3);
    hid_t g = H5Gopen2(r.f, "/prophesee/left", H5P_DEFAULT);
    for (const auto& [name, v] : {std::make_pair("width", 640), std::make_pair("height", 480)}) {
      hid_t s = H5Screate(H5S_SCALAR);
      hid_t a = H5Acreate2(g, name, H5T_NATIVE_INT, s, H5P_DEFAULT, H5P_DEFAULT);
      H5Awrite(a, H5T_NATIVE_INT, &v);
      H5Aclose(a);
      H5Sclose(s);
    }
    H5Gclose(g);
  }
  auto reader = OpenEventReader(dir.Join("bad.h5"));
  std::vector<Event> ev;
  reader->ReadWindow(0, 2000, &ev);
  reader->ReadWindow(1000, 3000, &ev);  // overlapping: counted once
  ASSERT_EQ(ev.size(), 2u);             // the valid ones only
  EXPECT_EQ(ev[0].x, 1);
  EXPECT_EQ(ev[1].x, 4);
  const EventDefects d = reader->Defects();
  EXPECT_EQ(d.outside_sensor, 1);
  EXPECT_EQ(d.bad_polarity, 1);
  EXPECT_EQ(d.Describe({640, 480}),
            "1 events outside the 640x480 sensor, 1 events with a polarity other than 0/1");
}

TEST(EventsH5, NotHdf5AndMissingFile) {
  testing::TempDir dir;
  testing::WriteTextFile(dir.Join("junk.h5"), "\x89HDF\r\n\x1a\n garbage garbage");
  EXPECT_THROW(OpenEventsH5(dir.Join("junk.h5")), Error);
  EXPECT_THROW(OpenEventsH5(dir.Join("nope.h5")), Error);
}

// h5py must see the layout M3ED tools expect (skipped without python3-h5py).
TEST(EventsH5, H5pySeesM3edLayout) {
  // Prefer the system interpreter (python3-h5py is a Debian package).
  std::string python = "/usr/bin/python3";
  if (testing::RunCommand(python + " -c 'import h5py'") != 0) python = "python3";
  if (testing::RunCommand(python + " -c 'import h5py'") != 0)
    GTEST_SKIP() << "python3 h5py not available";
  testing::TempDir dir;
  const std::string path = dir.Join("e.h5");
  const auto events = MakeEvents(5'000, 64, 48, 3);
  WriteEventsH5(path, events, {64, 48});
  const std::string script = dir.Join("check.py");
  testing::WriteTextFile(script, R"(import sys, h5py, numpy as np
f = h5py.File(sys.argv[1], 'r')
g = f['prophesee/left']
assert g['x'].dtype == np.uint16 and g['y'].dtype == np.uint16
assert g['t'].dtype == np.int64 and g['p'].dtype == np.int8
assert g['ms_map_idx'].dtype == np.uint64
assert g['t'].compression == 'gzip'
t = g['t'][:]
assert np.all(np.diff(t) >= 0)
ms = g['ms_map_idx'][:]
k = np.arange(len(ms)) * 1000
assert np.array_equal(ms, np.searchsorted(t, k, side='left'))
assert int(g.attrs['width']) == 64 and int(g.attrs['height']) == 48
print(len(t), int(t[-1]))
)");
  std::string out;
  ASSERT_EQ(testing::RunCommand(python + " " + script + " " + path, &out), 0) << out;
  EXPECT_EQ(out, "5000 " + std::to_string(events.back().t_us) + "\n");

  // And the other way: a file written by h5py (gzip + shuffle, odd chunks,
  // no width/height attributes) reads back exactly.
  const std::string script2 = dir.Join("write.py");
  testing::WriteTextFile(script2, R"(import sys, h5py, numpy as np
n = 12345
i = np.arange(n)
t = (i * 7 + i // 100).astype(np.int64)
with h5py.File(sys.argv[1], 'w') as f:
    g = f.create_group('prophesee/left')
    kw = dict(compression='gzip', shuffle=True, chunks=(777,))
    g.create_dataset('x', data=(i % 640).astype(np.uint16), **kw)
    g.create_dataset('y', data=(i % 480).astype(np.uint16), **kw)
    g.create_dataset('t', data=t, **kw)
    g.create_dataset('p', data=(i % 2).astype(np.int8), **kw)
    ms = np.searchsorted(t, np.arange(t[-1] // 1000 + 2) * 1000).astype(np.uint64)
    g.create_dataset('ms_map_idx', data=ms)
)");
  const std::string path2 = dir.Join("h5py.h5");
  ASSERT_EQ(testing::RunCommand(python + " " + script2 + " " + path2, &out), 0) << out;
  auto reader = OpenEventReader(path2);
  EXPECT_EQ(reader->Info().num_events, 12345);
  EXPECT_EQ(reader->Info().geometry.width, 640);  // from the largest x
  std::vector<Event> all;
  for (int64_t t0 = 0; t0 < 100'000; t0 += 5'000) reader->ReadWindow(t0, t0 + 5'000, &all);
  ASSERT_EQ(all.size(), 12345u);
  for (int64_t i = 0; i < 12345; ++i) {
    ASSERT_EQ(all[i].t_us, i * 7 + i / 100) << i;
    ASSERT_EQ(all[i].x, i % 640) << i;
    ASSERT_EQ(all[i].y, i % 480) << i;
    ASSERT_EQ(all[i].p, i % 2) << i;
  }
}

}  // namespace
}  // namespace evortho
