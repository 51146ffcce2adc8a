// Streaming reader for MCAP files and ROS 2 (rosbag2) bag folders.
//
// Format: "MCAP File Format Specification", https://mcap.dev/spec
// (github.com/foxglove/mcap, docs/specification/README.md). Summary:
//  * <Magic><Header><Data section>[<Summary>][<Summary Offset>]<Footer><Magic>,
//    magic = 89 4D 43 41 50 30 0D 0A ("\x89MCAP0\r\n").
//  * Record = u8 opcode + u64 LE content length + content; unknown opcodes
//    are skipped by length, unknown trailing fields of a record are ignored.
//  * Strings are u32-length-prefixed, maps u32-byte-length-prefixed, times
//    are u64 nanoseconds.
//  * Data section: Schema 0x03, Channel 0x04, Message 0x05, Chunk 0x06
//    (optionally zstd / lz4-frame compressed batch of Schema, Channel and
//    Message records, CRC32 of the uncompressed bytes), MessageIndex 0x07,
//    Attachment 0x09, Metadata 0x0C, then DataEnd 0x0F.
//  * Summary (optional; absent when the recorder lost power): copies of
//    Schema/Channel, ChunkIndex 0x08, Statistics 0x0B, SummaryOffset 0x0E.
//
// The reader scans forward and holds at most one decompressed chunk plus the
// current record in memory, handing out views into that buffer (no per-
// message copy). Truncated files are read up to the last complete record.
// rosbag2 splits a recording into <name>_0.mcap, <name>_1.mcap, ... next to
// a metadata.yaml (written at the end of recording: missing after a crash).
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

namespace evortho {

struct McapSchema {
  uint16_t id = 0;
  std::string name;      // e.g. "event_camera_msgs/msg/EventPacket"
  std::string encoding;  // e.g. "ros2msg"
  std::string data;      // the schema text/bytes
};

struct McapChannel {
  uint16_t id = 0;
  uint16_t schema_id = 0;  // 0 = no schema
  std::string topic;
  std::string message_encoding;  // e.g. "cdr"
  std::map<std::string, std::string> metadata;
};

// One message, pointing into the reader's buffers: `data` and `channel` are
// valid only during the callback that receives the view.
struct McapMessageView {
  uint16_t channel_id = 0;
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  const uint8_t* data = nullptr;
  size_t size = 0;
  // File offset of the enclosing Chunk record, or of the Message record when
  // unchunked: pass it to ReadMessagesAt() to read the message again later.
  uint64_t chunk_offset = 0;
  const McapChannel* channel = nullptr;  // nullptr if never declared
};

// Which messages a scan delivers. Empty sets mean "any"; when both are set a
// message must match both.
struct McapFilter {
  std::set<uint16_t> channel_ids;
  std::set<std::string> topics;
  bool empty() const { return channel_ids.empty() && topics.empty(); }
};

struct McapReaderOptions {
  // Verify the CRC32 of each chunk whose stored CRC is non-zero.
  bool check_crc = true;
  // Read channels, schemas, chunk indexes and statistics from the summary
  // section when the file has one (no scan needed for Describe()).
  bool use_summary = true;
  // With a filter and chunk indexes, skip chunks that hold no wanted channel
  // without reading them.
  bool skip_unwanted_chunks = true;
  // Upper bound on one decompressed chunk or one record loaded into memory,
  // bytes; guards against absurd sizes in corrupt files.
  uint64_t max_record_bytes = uint64_t{1} << 31;

  bool Check(std::string* error) const;
};

// Outcome of a forward scan.
struct McapScanSummary {
  uint64_t messages_delivered = 0;  // messages passed to the callback
  uint64_t chunks_read = 0;         // chunks decompressed
  uint64_t chunks_skipped = 0;      // chunks skipped via the chunk index
  bool stopped_by_callback = false;
  bool reached_footer = false;  // the scan ended at a complete Footer + magic
  // The file ended before the Footer (power loss, copy cut short): every
  // complete record before `stopped_at_byte` was read.
  bool truncated = false;
  uint64_t stopped_at_byte = 0;  // start of the first incomplete record
};

// Location and extent of one chunk, from a ChunkIndex record.
struct McapChunkInfo {
  uint64_t offset = 0;  // file offset of the Chunk record
  uint64_t length = 0;  // bytes, including opcode and length prefix
  uint64_t message_start_time_ns = 0;
  uint64_t message_end_time_ns = 0;
  std::vector<uint16_t> channel_ids;  // channels with a MessageIndex (may be
                                      // empty: no message index written)
  std::string compression;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
};

struct McapChannelStats {
  uint64_t message_count = 0;
  uint64_t start_time_ns = 0;  // first/last log time (see McapDescription)
  uint64_t end_time_ns = 0;
};

// Per-channel message counts and time ranges of one file.
struct McapDescription {
  std::map<uint16_t, McapChannelStats> channels;
  uint64_t message_count = 0;
  uint64_t start_time_ns = 0;
  uint64_t end_time_ns = 0;
  uint64_t chunk_count = 0;
  // True: from the Statistics record without a scan; per-channel times are
  // then bounds at chunk granularity (the file range when chunks carry no
  // message index). False: from a full scan, exact.
  bool from_summary = false;
  McapScanSummary scan;  // when from a scan: how it ended
};

// Reads one MCAP file. Throws evortho::Error naming the file and the record
// or chunk ("chunk 3 at byte 123456") for a bad magic ("not an MCAP file"),
// malformed records, CRC mismatches and unknown compressions; truncation after
// a valid magic is not an error (see McapScanSummary::truncated).
// Not thread-safe; ReadMessagesAt() may be called from inside a callback of
// ForEachMessage().
class McapReader {
 public:
  explicit McapReader(const std::string& path, const McapReaderOptions& options = {});
  ~McapReader();
  McapReader(const McapReader&) = delete;
  McapReader& operator=(const McapReader&) = delete;

  const std::string& path() const;
  uint64_t file_size_bytes() const;
  const std::string& profile() const;  // Header profile, e.g. "ros2"
  const std::string& library() const;  // Header library (writer name)
  // True when a valid summary section was read at open.
  bool has_summary() const;

  // Schemas/channels known so far: all of them after open when the file has
  // a summary, otherwise those met by scans so far (all after a full scan).
  const std::map<uint16_t, McapSchema>& schemas() const;
  const std::map<uint16_t, McapChannel>& channels() const;
  // From the summary's ChunkIndex records (empty without summary).
  const std::vector<McapChunkInfo>& chunk_indexes() const;
  // Metadata records (name -> key/values) met by scans so far.
  const std::map<std::string, std::map<std::string, std::string>>& metadata() const;

  // Calls fn for each message passing `filter`, in file order; fn returns
  // false to stop. Logs a warning naming the file and byte offset when the
  // file is truncated.
  McapScanSummary ForEachMessage(const std::function<bool(const McapMessageView&)>& fn,
                                 const McapFilter& filter = {});

  // Random access: calls fn for the messages of the Chunk (or the single
  // Message) record at `chunk_offset`, a McapMessageView::chunk_offset from an
  // earlier scan. Throws evortho::Error when no such record is there.
  void ReadMessagesAt(uint64_t chunk_offset, const std::function<bool(const McapMessageView&)>& fn,
                      const McapFilter& filter = {});

  // Message counts and time ranges: from the Statistics record when the
  // summary has per-channel counts, else by a full scan.
  McapDescription Describe();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// True when the file starts with the MCAP magic.
bool LooksLikeMcap(const std::string& path);

// True for a folder holding a rosbag2 metadata.yaml or at least one *.mcap
// (metadata.yaml is missing when the recorder died).
bool IsRosBagFolder(const std::string& dir);

// The split files of a rosbag2 MCAP bag in recording order: from
// metadata.yaml `relative_file_paths` when present (missing files skipped with
// a warning), else the *.mcap files sorted by their trailing _N number.
// Throws evortho::Error for a non-MCAP storage, file-compressed splits or a
// folder without MCAP files.
std::vector<std::string> RosBagMcapFiles(const std::string& dir);

// One message of a multi-file stream.
struct McapStreamMessage {
  size_t file_index = 0;  // into McapMultiReader's files
  McapMessageView message;
};

struct McapMultiScanSummary {
  std::vector<McapScanSummary> files;  // one per file scanned
  uint64_t messages_delivered = 0;
  bool stopped_by_callback = false;
  bool truncated() const;  // any file truncated
};

// Several MCAP files (the splits of one bag) read as one message stream.
// Channel ids are per file: filter by topic and use message.channel->topic.
class McapMultiReader {
 public:
  explicit McapMultiReader(const std::vector<std::string>& paths,
                           const McapReaderOptions& options = {});
  // The files of a rosbag2 folder (RosBagMcapFiles) or a single .mcap file.
  static McapMultiReader Open(const std::string& bag_path, const McapReaderOptions& options = {});

  size_t file_count() const { return readers_.size(); }
  McapReader& file(size_t index) { return *readers_.at(index); }

  // Files in order, messages in file order; a truncated file is read up to
  // its cut and the stream goes on with the next file.
  McapMultiScanSummary ForEachMessage(const std::function<bool(const McapStreamMessage&)>& fn,
                                      const std::set<std::string>& topics = {});

 private:
  std::vector<std::unique_ptr<McapReader>> readers_;
};

}  // namespace evortho
