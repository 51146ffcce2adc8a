// Tests of the MCAP reader (io/mcap.h) against files written by the test
// writer (tests/io/mcap_writer.h) with known content.
#include "io/mcap.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "core/error.h"
#include "core/logging.h"
#include "tests/io/mcap_writer.h"
#include "tests/testing/testing.h"

namespace evortho {
namespace {

using testing::McapChunkLayout;
using testing::McapTestMessage;
using testing::McapWriter;
using testing::McapWriterOptions;
using testing::TempDir;

// Collects warnings (and silences them) while alive.
class CapturedWarnings {
 public:
  CapturedWarnings() : sink_(std::make_shared<Sink>()) { SetSink(sink_); }
  ~CapturedWarnings() { SetSink(std::make_shared<StderrSink>()); }
  const std::vector<std::string>& lines() const { return sink_->lines; }
  void Clear() { sink_->lines.clear(); }

 private:
  struct Sink : ProgressSink {
    void Log(LogLevel level, const std::string&, const std::string& m) override {
      if (level == LogLevel::kWarning) lines.push_back(m);
    }
    void Progress(const std::string&, int64_t, int64_t) override {}
    std::vector<std::string> lines;
  };
  std::shared_ptr<Sink> sink_;
};

struct Msg {
  uint16_t channel = 0;
  uint32_t sequence = 0;
  uint64_t log_ns = 0, publish_ns = 0;
  std::string data;
  bool operator==(const Msg& o) const {
    return channel == o.channel && sequence == o.sequence && log_ns == o.log_ns &&
           publish_ns == o.publish_ns && data == o.data;
  }
};

Msg FromView(const McapMessageView& v) {
  return Msg{v.channel_id, v.sequence, v.log_time_ns, v.publish_time_ns,
             std::string(reinterpret_cast<const char*>(v.data), v.size)};
}

const char* kTopics[] = {"/event_camera/events", "/flir/image_raw/compressed", "/VN100T/imu"};

// Random messages on 3 channels (ids 0..2), increasing log times.
std::vector<Msg> RandomMessages(int n, uint32_t seed, size_t max_bytes = 1500) {
  std::mt19937 rng(seed);
  std::vector<Msg> out;
  uint64_t t = 1'700'000'000'000'000'000ull;
  std::vector<uint32_t> seq(3, 0);
  for (int i = 0; i < n; ++i) {
    Msg m;
    m.channel = uint16_t(rng() % 3);
    m.sequence = seq[m.channel]++;
    t += 1 + rng() % 5'000'000;
    m.log_ns = t;
    m.publish_ns = t - rng() % 1000;
    m.data.resize(i == n - 1 ? 1 + rng() % max_bytes : rng() % max_bytes);
    for (char& c : m.data) c = char(rng());
    out.push_back(std::move(m));
  }
  return out;
}

// Writes `messages` with 3 channels declared first; returns the writer
// (closed) for its layout.
std::unique_ptr<McapWriter> WriteFile(const std::string& path, const std::vector<Msg>& messages,
                                      const McapWriterOptions& options) {
  auto w = std::make_unique<McapWriter>(path, options);
  const uint16_t schema = w->AddSchema("evortho_test/msg/Blob", "ros2msg", "uint8[] data");
  for (int c = 0; c < 3; ++c)
    w->AddChannel(schema, kTopics[c], "cdr", {{"offered_qos_profiles", ""}});
  for (const Msg& m : messages)
    w->AddMessage(m.channel, m.sequence, m.log_ns, m.publish_ns, m.data);
  w->Close();
  return w;
}

std::vector<Msg> ReadAll(McapReader& reader, McapScanSummary* summary = nullptr,
                         const McapFilter& filter = {}) {
  std::vector<Msg> out;
  McapScanSummary s = reader.ForEachMessage(
      [&](const McapMessageView& v) {
        out.push_back(FromView(v));
        return true;
      },
      filter);
  if (summary) *summary = s;
  return out;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}

struct Layout {
  bool chunked;
  std::string compression;
  bool message_indexes;
  bool summary;
};

class McapRoundTrip : public ::testing::TestWithParam<Layout> {};

TEST_P(McapRoundTrip, ReadsExactMessagesChannelsAndCounts) {
  const Layout layout = GetParam();
  TempDir dir;
  const std::string path = dir.Join("a.mcap");
  McapWriterOptions opt;
  opt.chunked = layout.chunked;
  opt.compression = layout.compression;
  opt.message_indexes = layout.message_indexes;
  opt.summary = layout.summary;
  opt.chunk_target_bytes = 8 * 1024;
  const std::vector<Msg> truth = RandomMessages(400, 7);
  auto writer = WriteFile(path, truth, opt);
  if (layout.chunked) {
    EXPECT_GT(writer->chunks().size(), 10u);
  }

  McapReader reader(path);
  EXPECT_EQ(reader.has_summary(), layout.summary);
  EXPECT_EQ(reader.profile(), "ros2");
  McapScanSummary s;
  const std::vector<Msg> got = ReadAll(reader, &s);
  ASSERT_EQ(got.size(), truth.size());
  for (size_t i = 0; i < truth.size(); ++i) ASSERT_EQ(got[i], truth[i]) << i;
  EXPECT_FALSE(s.truncated);
  EXPECT_TRUE(s.reached_footer);
  EXPECT_EQ(s.messages_delivered, truth.size());
  EXPECT_EQ(s.chunks_read, writer->chunks().size());

  ASSERT_EQ(reader.channels().size(), 3u);
  for (uint16_t c = 0; c < 3; ++c) {
    EXPECT_EQ(reader.channels().at(c).topic, kTopics[c]);
    EXPECT_EQ(reader.channels().at(c).message_encoding, "cdr");
    EXPECT_EQ(reader.channels().at(c).schema_id, 1);
    EXPECT_EQ(reader.channels().at(c).metadata.count("offered_qos_profiles"), 1u);
  }
  ASSERT_EQ(reader.schemas().size(), 1u);
  EXPECT_EQ(reader.schemas().at(1).name, "evortho_test/msg/Blob");
  EXPECT_EQ(reader.schemas().at(1).data, "uint8[] data");

  // Counts and times: from Statistics (fresh reader, no scan) or a scan.
  McapReader fresh(path);
  const McapDescription d = fresh.Describe();
  EXPECT_EQ(d.from_summary, layout.summary);
  EXPECT_EQ(d.message_count, truth.size());
  EXPECT_EQ(d.start_time_ns, truth.front().log_ns);
  EXPECT_EQ(d.end_time_ns, truth.back().log_ns);
  for (uint16_t c = 0; c < 3; ++c) {
    std::vector<uint64_t> times;
    for (const Msg& m : truth)
      if (m.channel == c) times.push_back(m.log_ns);
    const McapChannelStats& cs = d.channels.at(c);
    EXPECT_EQ(cs.message_count, times.size());
    if (d.from_summary) {  // bounds
      EXPECT_LE(cs.start_time_ns, times.front());
      EXPECT_GE(cs.end_time_ns, times.back());
    } else {
      EXPECT_EQ(cs.start_time_ns, times.front());
      EXPECT_EQ(cs.end_time_ns, times.back());
    }
  }
  if (layout.summary && layout.chunked) {
    EXPECT_EQ(fresh.chunk_indexes().size(), writer->chunks().size());
  }
}

INSTANTIATE_TEST_SUITE_P(
    Layouts, McapRoundTrip,
    ::testing::Values(Layout{false, "", false, false}, Layout{false, "", false, true},
                      Layout{true, "", true, true}, Layout{true, "zstd", true, true},
                      Layout{true, "lz4", true, true}, Layout{true, "zstd", false, false},
                      Layout{true, "lz4", true, false}, Layout{true, "zstd", false, true}));

TEST(McapReader, RandomAccessReturnsTheSameMessages) {
  for (bool chunked : {true, false}) {
    TempDir dir;
    const std::string path = dir.Join("a.mcap");
    McapWriterOptions opt;
    opt.chunked = chunked;
    opt.chunk_target_bytes = 4096;
    const std::vector<Msg> truth = RandomMessages(150, 11);
    WriteFile(path, truth, opt);
    McapReader reader(path);
    std::map<uint64_t, std::vector<Msg>> by_offset;
    std::vector<Msg> nested;
    reader.ForEachMessage([&](const McapMessageView& v) {
      by_offset[v.chunk_offset].push_back(FromView(v));
      // Random access from inside a scan must not disturb the scan.
      if (v.sequence % 7 == 0 && v.channel_id == 1) {
        reader.ReadMessagesAt(v.chunk_offset, [&](const McapMessageView& w) {
          if (w.channel_id == v.channel_id && w.sequence == v.sequence)
            nested.push_back(FromView(w));
          return true;
        });
      }
      return true;
    });
    EXPECT_GT(by_offset.size(), chunked ? 10u : 149u);
    for (const auto& [offset, msgs] : by_offset) {
      std::vector<Msg> again;
      reader.ReadMessagesAt(offset, [&](const McapMessageView& v) {
        EXPECT_EQ(v.chunk_offset, offset);
        again.push_back(FromView(v));
        return true;
      });
      EXPECT_EQ(again, msgs);
    }
    std::vector<Msg> want;
    for (const Msg& m : truth)
      if (m.channel == 1 && m.sequence % 7 == 0) want.push_back(m);
    EXPECT_EQ(nested, want);
    EXPECT_THROW(reader.ReadMessagesAt(3, [](const McapMessageView&) { return true; }), Error);
    EXPECT_THROW(reader.ReadMessagesAt(reader.file_size_bytes() - 4,
                                       [](const McapMessageView&) { return true; }),
                 Error);
  }
}

TEST(McapReader, FiltersByChannelAndTopicAndSkipsChunks) {
  TempDir dir;
  const std::string path = dir.Join("a.mcap");
  // Channel 0 alone in the first half, channels 1/2 in the second: the chunk
  // index lets a scan for channel 0 skip the second half's chunks.
  std::vector<Msg> truth = RandomMessages(300, 3, 500);
  for (size_t i = 0; i < truth.size(); ++i) truth[i].channel = i < 150 ? 0 : uint16_t(1 + i % 2);
  McapWriterOptions opt;
  opt.chunk_target_bytes = 2048;
  WriteFile(path, truth, opt);

  McapReader reader(path);
  McapFilter f;
  f.topics = {kTopics[0]};
  McapScanSummary s;
  std::vector<Msg> got = ReadAll(reader, &s, f);
  std::vector<Msg> want(truth.begin(), truth.begin() + 150);
  EXPECT_EQ(got, want);
  EXPECT_GT(s.chunks_skipped, 5u);

  McapFilter g;
  g.channel_ids = {2};
  got = ReadAll(reader, &s, g);
  want.clear();
  for (const Msg& m : truth)
    if (m.channel == 2) want.push_back(m);
  EXPECT_EQ(got, want);

  // Stop early.
  int n = 0;
  s = reader.ForEachMessage([&](const McapMessageView&) { return ++n < 10; });
  EXPECT_EQ(n, 10);
  EXPECT_TRUE(s.stopped_by_callback);
  EXPECT_FALSE(s.truncated);
}

TEST(McapReader, SkipsUnknownOpcodesAndReadsMetadata) {
  TempDir dir;
  const std::string path = dir.Join("a.mcap");
  for (bool chunked : {true, false}) {
    McapWriterOptions opt;
    opt.chunked = chunked;
    McapWriter w(path, opt);
    const uint16_t ch = w.AddChannel(0, "/a", "cdr");
    w.AddMessage(ch, 1, 10, 10, "one");
    w.AddRecord(0x80, std::string(37, 'x'));  // application extension
    w.AddRecord(0x42, "");                    // future MCAP record
    w.AddMetadata("rig", {{"camera", "IMX636"}, {"site", "field"}});
    w.AddMessage(ch, 2, 20, 20, "two");
    w.Close();
    McapReader reader(path);
    McapScanSummary s;
    const std::vector<Msg> got = ReadAll(reader, &s);
    ASSERT_EQ(got.size(), 2u);
    EXPECT_EQ(got[0].data, "one");
    EXPECT_EQ(got[1].data, "two");
    EXPECT_EQ(got[1].sequence, 2u);
    EXPECT_TRUE(s.reached_footer);
    EXPECT_EQ(reader.metadata().at("rig").at("camera"), "IMX636");
  }
}

TEST(McapReader, BadMagicIsNotAnMcapFile) {
  TempDir dir;
  const std::string path = dir.Join("bad.mcap");
  WriteBytes(path, "PK\x03\x04 this is a zip, not an mcap file.....");
  EXPECT_FALSE(LooksLikeMcap(path));
  try {
    McapReader r(path);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(e.message().find("not an MCAP file"), std::string::npos);
    EXPECT_EQ(e.file(), path);
  }
  WriteBytes(path, "");
  EXPECT_THROW(McapReader r(path), Error);
  WriteBytes(path, std::string("\x89MCA", 4));
  EXPECT_THROW(McapReader r(path), Error);
  EXPECT_THROW(McapReader r(dir.Join("missing.mcap")), Error);
  // Magic followed by a record that is not a Header.
  WriteBytes(path, std::string("\x89MCAP0\r\n\x05\x01\0\0\0\0\0\0\0x", 18));
  EXPECT_THROW(McapReader r(path), Error);
}

// The start of the top-level item holding byte `cut` (records, trailing
// magic): where a reader of the file cut at `cut` must report it stopped.
uint64_t ItemStartAt(const McapWriter& w, uint64_t cut) {
  uint64_t start = 8;
  std::vector<uint64_t> items = w.record_offsets();
  items.push_back(w.bytes().size() - 8);
  for (uint64_t s : items)
    if (s <= cut) start = std::max(start, s);
  return start;
}

TEST(McapReader, TruncatedFilesKeepEveryCompleteMessage) {
  for (bool chunked : {true, false}) {
    TempDir dir;
    const std::string path = dir.Join("full.mcap");
    McapWriterOptions opt;
    opt.chunked = chunked;
    opt.chunk_target_bytes = 4096;
    const std::vector<Msg> truth = RandomMessages(120, 5, 800);
    auto w = WriteFile(path, truth, opt);
    const std::string& bytes = w->bytes();
    const auto& records = w->record_offsets();
    std::vector<uint64_t> cuts = {8,                          // magic only
                                  13,                         // inside the header
                                  records[1],                 // between records (after the header)
                                  records[5] + 3,             // inside a record head
                                  w->data_end_offset(),       // before DataEnd
                                  w->data_end_offset() + 13,  // after DataEnd, before the footer
                                  w->footer_offset() + 10,    // inside the footer
                                  bytes.size() - 3};          // inside the trailing magic
    if (chunked) {
      const auto& c = w->chunks()[3];
      cuts.push_back(c.offset + c.length / 2);  // inside a chunk
      cuts.push_back(c.offset + c.length);      // right after a chunk
    } else {
      cuts.push_back(records[40] + 30);  // inside a message
    }
    for (uint64_t cut : cuts) {
      SCOPED_TRACE(cut);
      const std::string cut_path = dir.Join("cut.mcap");
      WriteBytes(cut_path, bytes.substr(0, cut));
      McapReader reader(cut_path);
      EXPECT_FALSE(reader.has_summary());
      McapScanSummary s;
      CapturedWarnings warnings;
      const std::vector<Msg> got = ReadAll(reader, &s);
      // One warning naming the file and the byte where the data stopped.
      ASSERT_EQ(warnings.lines().size(), 1u);
      EXPECT_NE(warnings.lines()[0].find(cut_path), std::string::npos);
      EXPECT_NE(warnings.lines()[0].find("byte " + std::to_string(ItemStartAt(*w, cut))),
                std::string::npos)
          << warnings.lines()[0];
      size_t complete = 0;
      while (complete < truth.size() && w->message_complete_offsets()[complete] <= cut) ++complete;
      ASSERT_EQ(got.size(), complete);
      EXPECT_TRUE(std::equal(got.begin(), got.end(), truth.begin()));
      EXPECT_TRUE(s.truncated);
      EXPECT_FALSE(s.reached_footer);
      EXPECT_EQ(s.stopped_at_byte, ItemStartAt(*w, cut));
      const McapDescription d = reader.Describe();
      EXPECT_EQ(d.message_count, complete);
      EXPECT_TRUE(d.scan.truncated);
    }
  }
}

TEST(McapReader, CorruptChunkWithCrcThrowsNamingTheChunk) {
  for (const std::string compression : {"", "zstd", "lz4"}) {
    SCOPED_TRACE(compression);
    TempDir dir;
    const std::string path = dir.Join("a.mcap");
    McapWriterOptions opt;
    opt.compression = compression;
    opt.chunk_target_bytes = 4096;
    auto w = WriteFile(path, RandomMessages(100, 9, 900), opt);
    const McapChunkLayout c = w->chunks().at(2);
    std::string bytes = w->bytes();
    // The last byte of the records is payload of the chunk's last message.
    const uint64_t at = compression.empty() ? c.records_offset + c.records_size - 1
                                            : c.records_offset + c.records_size / 2;
    bytes[at] = char(bytes[at] ^ 0x5A);
    WriteBytes(path, bytes);
    McapReader reader(path);
    try {
      ReadAll(reader);
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.field(), "chunk 2 at byte " + std::to_string(c.offset)) << e.what();
      if (compression.empty()) {
        EXPECT_NE(e.message().find("CRC32 mismatch"), std::string::npos);
      }
    }
    EXPECT_THROW(reader.ReadMessagesAt(c.offset, [](const McapMessageView&) { return true; }),
                 Error);
  }
}

TEST(McapReader, ZeroCrcIsNotChecked) {
  TempDir dir;
  const std::string path = dir.Join("a.mcap");
  McapWriterOptions opt;
  opt.compression = "";
  opt.chunk_crc = false;
  std::vector<Msg> truth = RandomMessages(60, 13, 700);
  auto w = WriteFile(path, truth, opt);
  const McapChunkLayout c = w->chunks().at(0);
  std::string bytes = w->bytes();
  const uint64_t at = c.records_offset + c.records_size - 1;
  bytes[at] = char(bytes[at] ^ 0x01);
  WriteBytes(path, bytes);
  McapReader reader(path);
  const std::vector<Msg> got = ReadAll(reader);
  ASSERT_EQ(got.size(), truth.size());
  int differing = 0;
  for (size_t i = 0; i < got.size(); ++i) differing += !(got[i] == truth[i]);
  EXPECT_EQ(differing, 1);  // the corrupted payload byte passes unchecked
}

TEST(McapReader, UnknownCompressionIsAnError) {
  TempDir dir;
  const std::string path = dir.Join("a.mcap");
  // A hand-made chunk with compression "brotli" and no records.
  McapWriterOptions opt;
  opt.compression = "";
  std::string chunk;
  auto put64 = [&](uint64_t v) { chunk.append(reinterpret_cast<char*>(&v), 8); };
  put64(0);
  put64(0);
  put64(0);
  uint32_t crc = 0, len = 6;
  chunk.append(reinterpret_cast<char*>(&crc), 4);
  chunk.append(reinterpret_cast<char*>(&len), 4);
  chunk += "brotli";
  put64(0);
  McapWriter w2(path, opt);
  w2.AddRecord(0x06, chunk);
  w2.Close();
  McapReader reader(path);
  try {
    ReadAll(reader);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(e.message().find("brotli"), std::string::npos);
    EXPECT_NE(e.field().find("chunk 0 at byte"), std::string::npos);
  }
}

std::vector<McapTestMessage> BagMessages(int n, uint32_t seed) {
  std::vector<McapTestMessage> out;
  for (const Msg& m : RandomMessages(n, seed, 300))
    out.push_back({kTopics[m.channel], m.sequence, m.log_ns, m.publish_ns, m.data});
  return out;
}

std::vector<McapTestMessage> ReadStream(McapMultiReader& reader, McapMultiScanSummary* s = nullptr,
                                        const std::set<std::string>& t = {}) {
  std::vector<McapTestMessage> got;
  McapMultiScanSummary sum = reader.ForEachMessage(
      [&](const McapStreamMessage& sm) {
        const McapMessageView& v = sm.message;
        EXPECT_NE(v.channel, nullptr);
        got.push_back({v.channel ? v.channel->topic : "", v.sequence, v.log_time_ns,
                       v.publish_time_ns,
                       std::string(reinterpret_cast<const char*>(v.data), v.size)});
        return true;
      },
      t);
  if (s) *s = sum;
  return got;
}

bool Same(const McapTestMessage& a, const McapTestMessage& b) {
  return a.topic == b.topic && a.sequence == b.sequence && a.log_time_ns == b.log_time_ns &&
         a.publish_time_ns == b.publish_time_ns && a.data == b.data;
}

TEST(McapBag, SplitFolderReadsAsOneStream) {
  TempDir dir;
  const std::string bag = dir.Join("rosbag2_2024_05_01-10_00_00");
  const auto truth = BagMessages(500, 21);
  McapWriterOptions opt;
  opt.chunk_target_bytes = 4096;
  const auto files = testing::WriteRosBagFolder(bag, "rosbag2_2024_05_01-10_00_00", truth, 3, opt);
  EXPECT_TRUE(IsRosBagFolder(bag));
  EXPECT_FALSE(IsRosBagFolder(dir.Join("nothing")));
  EXPECT_EQ(RosBagMcapFiles(bag), files);
  McapMultiReader reader = McapMultiReader::Open(bag);
  ASSERT_EQ(reader.file_count(), 3u);
  // Channel ids differ between the split files.
  EXPECT_NE(reader.file(0).channels().begin()->second.topic,
            reader.file(1).channels().begin()->second.topic);
  McapMultiScanSummary s;
  const auto got = ReadStream(reader, &s);
  ASSERT_EQ(got.size(), truth.size());
  for (size_t i = 0; i < got.size(); ++i) ASSERT_TRUE(Same(got[i], truth[i])) << i;
  EXPECT_EQ(s.files.size(), 3u);
  EXPECT_FALSE(s.truncated());

  // Topic filter across files.
  const auto imu = ReadStream(reader, nullptr, {"/VN100T/imu"});
  std::vector<McapTestMessage> want;
  for (const auto& m : truth)
    if (m.topic == "/VN100T/imu") want.push_back(m);
  ASSERT_EQ(imu.size(), want.size());
  for (size_t i = 0; i < imu.size(); ++i) EXPECT_TRUE(Same(imu[i], want[i]));
}

TEST(McapBag, WithoutMetadataSortsSplitsByNumberAndReadsTruncatedTail) {
  TempDir dir;
  const std::string bag = dir.Join("bag");
  const auto truth = BagMessages(240, 4);
  McapWriterOptions opt;
  opt.summary = false;  // like a recording that died
  const auto files = testing::WriteRosBagFolder(bag, "flight", truth, 12, opt, false);
  EXPECT_TRUE(IsRosBagFolder(bag));
  EXPECT_EQ(RosBagMcapFiles(bag), files);  // flight_2 before flight_10
  // Cut the last split inside its data.
  std::filesystem::resize_file(files.back(), std::filesystem::file_size(files.back()) / 2);
  McapMultiReader reader = McapMultiReader::Open(bag);
  McapMultiScanSummary s;
  const auto got = ReadStream(reader, &s);
  EXPECT_TRUE(s.truncated());
  EXPECT_TRUE(s.files.back().truncated);
  EXPECT_GE(got.size(), 220u);  // 11 complete files of 20
  EXPECT_LT(got.size(), truth.size());
  for (size_t i = 0; i < got.size(); ++i) ASSERT_TRUE(Same(got[i], truth[i]));
}

TEST(McapBag, MetadataErrors) {
  TempDir dir;
  const std::string bag = dir.Join("bag");
  testing::WriteRosBagFolder(bag, "b", BagMessages(30, 2), 2);
  const std::string yaml = bag + "/metadata.yaml";
  std::string text = testing::ReadTextFile(yaml);
  const std::string good = text;
  text.replace(text.find("storage_identifier: mcap"), 24, "storage_identifier: sqlite3");
  testing::WriteTextFile(yaml, text);
  try {
    RosBagMcapFiles(bag);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_EQ(e.field(), "storage_identifier");
    EXPECT_NE(e.message().find("sqlite3"), std::string::npos);
  }
  testing::WriteTextFile(yaml, "rosbag2_bagfile_information: [unclosed");
  EXPECT_THROW(RosBagMcapFiles(bag), Error);
  // A listed file that is missing is skipped.
  testing::WriteTextFile(yaml, good);
  std::filesystem::remove(bag + "/b_1.mcap");
  EXPECT_EQ(RosBagMcapFiles(bag).size(), 1u);
  EXPECT_THROW(RosBagMcapFiles(dir.Join("none")), Error);
}

// Random single-byte corruptions and truncations of small files: each must
// read or throw evortho::Error (never crash, never another exception).
TEST(McapReader, FuzzedFilesReadOrThrow) {
  TempDir dir;
  std::mt19937 rng(2024);
  std::vector<std::string> originals;
  const Layout layouts[] = {{true, "zstd", true, true},
                            {true, "lz4", true, true},
                            {true, "", true, true},
                            {false, "", false, true}};
  for (const Layout& l : layouts) {
    McapWriterOptions opt;
    opt.chunked = l.chunked;
    opt.compression = l.compression;
    opt.chunk_target_bytes = 700;
    originals.push_back(
        WriteFile(dir.Join("orig.mcap"), RandomMessages(30, 17, 120), opt)->bytes());
  }
  CapturedWarnings quiet;
  const char* env = std::getenv("EVORTHO_MCAP_FUZZ_ITERATIONS");
  const int iterations = env ? std::atoi(env) : 200;
  int errors = 0, reads = 0;
  for (int i = 0; i < iterations; ++i) {
    std::string bytes = originals[i % originals.size()];
    if (rng() % 4 == 0) {
      bytes.resize(rng() % bytes.size());
    } else {
      const size_t at = rng() % bytes.size();
      bytes[at] = char(bytes[at] ^ (1 + rng() % 255));
    }
    const std::string path = dir.Join("fuzz.mcap");
    WriteBytes(path, bytes);
    try {
      McapReader reader(path);
      std::vector<uint64_t> offsets;
      reader.ForEachMessage([&](const McapMessageView& v) {
        offsets.push_back(v.chunk_offset);
        return true;
      });
      reader.Describe();
      for (uint64_t o : offsets)
        reader.ReadMessagesAt(o, [](const McapMessageView&) { return true; });
      ++reads;
    } catch (const Error&) {
      ++errors;
    }
  }
  EXPECT_EQ(reads + errors, iterations);
  EXPECT_GT(reads, 0);
  EXPECT_GT(errors, 0);
}

// Throughput on zstd-chunked event packets (EVT3: 2 bytes per event). Not
// run by default (timing on a shared machine); run with
// --gtest_also_run_disabled_tests.
TEST(McapReader, DISABLED_ThroughputZstdEventPackets) {
  TempDir dir;
  const std::string path = dir.Join("events.mcap");
  McapWriterOptions opt;
  opt.chunk_target_bytes = 4 << 20;
  McapWriter w(path, opt);
  const uint16_t ch = w.AddChannel(0, "/event_camera/events", "cdr");
  std::mt19937 rng(1);
  const size_t packet_bytes = 64 * 1024;  // 32k events per packet
  const int packets = 3200;               // ~200 MB, ~100 M events
  std::string packet(packet_bytes, '\0');
  for (int p = 0; p < packets; ++p) {
    // EVT3-like words: low-entropy type nibbles, random coordinates.
    for (size_t i = 0; i + 1 < packet_bytes; i += 2) {
      const uint16_t word = uint16_t((rng() % 3 == 0 ? 0x6000 : 0x2000) | (rng() & 0x7FF));
      std::memcpy(&packet[i], &word, 2);
    }
    w.AddMessage(ch, p, 1000 + p, 1000 + p, packet);
  }
  w.Close();
  McapReader reader(path);
  const auto t0 = std::chrono::steady_clock::now();
  uint64_t bytes = 0, sum = 0;
  reader.ForEachMessage([&](const McapMessageView& v) {
    bytes += v.size;
    sum += v.data[v.size / 2];  // touch the payload
    return true;
  });
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double mev_per_s = bytes / 2.0 / s / 1e6;
  std::printf(
      "read %.0f MB of payload in %.3f s: %.0f MB/s = %.0f M events/s "
      "(file %.0f MB, checksum %llu)\n",
      bytes / 1e6, s, bytes / 1e6 / s, mev_per_s, reader.file_size_bytes() / 1e6,
      (unsigned long long)sum);
  EXPECT_EQ(bytes, uint64_t(packets) * packet_bytes);
  EXPECT_GE(mev_per_s, 50.0);
}

TEST(McapReader, OptionsCheck) {
  McapReaderOptions o;
  std::string error;
  EXPECT_TRUE(o.Check(&error));
  o.max_record_bytes = 10;
  EXPECT_FALSE(o.Check(&error));
  EXPECT_FALSE(error.empty());
}

}  // namespace
}  // namespace evortho
