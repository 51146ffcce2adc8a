// A small MCAP writer for tests and benchmarks only (not shipped): Header,
// Schema, Channel, Message, optional chunks (none / zstd / lz4 frame) with
// CRC32, MessageIndex records, a summary section and Footer, following
// https://mcap.dev/spec. Also writes rosbag2 bag folders (metadata.yaml +
// <name>_<i>.mcap splits). Records the layout (record offsets, chunks) so
// tests can cut or corrupt files at known places.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace evortho::testing {

struct McapWriterOptions {
  // Put Schema/Channel/Message records into Chunk records.
  bool chunked = true;
  // Chunk compression: "" (none), "zstd" or "lz4" (LZ4 frame format).
  std::string compression = "zstd";
  // A chunk is closed once its uncompressed records reach this many bytes.
  size_t chunk_target_bytes = 16 * 1024;
  // Write the CRC32 of each chunk's records (false: write 0 = "no CRC").
  bool chunk_crc = true;
  // Write MessageIndex records after each chunk.
  bool message_indexes = true;
  // Write the summary section (Schema/Channel copies, ChunkIndex,
  // Statistics, SummaryOffset); false leaves summary_start = 0.
  bool summary = true;
  std::string profile = "ros2";
};

struct McapChunkLayout {
  uint64_t offset = 0;          // Chunk record (opcode byte)
  uint64_t length = 0;          // whole record, bytes
  uint64_t records_offset = 0;  // first byte of the (compressed) records
  uint64_t records_size = 0;
};

// Buffers the file in memory and writes it on Close().
class McapWriter {
 public:
  explicit McapWriter(std::string path, McapWriterOptions options = {});
  ~McapWriter();  // closes when Close() was not called
  McapWriter(const McapWriter&) = delete;
  McapWriter& operator=(const McapWriter&) = delete;

  uint16_t AddSchema(const std::string& name, const std::string& encoding, const std::string& data);
  uint16_t AddChannel(uint16_t schema_id, const std::string& topic,
                      const std::string& message_encoding = "cdr",
                      const std::map<std::string, std::string>& metadata = {});
  void AddMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                  uint64_t publish_time_ns, const std::string& data);
  void AddMetadata(const std::string& name, const std::map<std::string, std::string>& metadata);
  // A raw top-level record (e.g. an unknown opcode); closes the open chunk.
  void AddRecord(uint8_t opcode, const std::string& content);
  void FlushChunk();
  // Writes DataEnd, the summary (if enabled), Footer and magic, then the file.
  void Close();

  // Layout, valid after Close().
  const std::vector<uint64_t>& record_offsets() const { return records_; }
  // For each message in order: the end offset of the top-level record that
  // holds it (its chunk, or itself). A cut at or after it keeps the message.
  const std::vector<uint64_t>& message_complete_offsets() const { return message_complete_; }
  const std::vector<McapChunkLayout>& chunks() const { return chunks_; }
  uint64_t data_end_offset() const { return data_end_offset_; }
  uint64_t footer_offset() const { return footer_offset_; }
  const std::string& bytes() const { return out_; }

 private:
  void Record(uint8_t opcode, const std::string& content);
  void ChunkRecord(uint8_t opcode, const std::string& content);
  void WriteSummary();

  std::string path_;
  McapWriterOptions options_;
  bool closed_ = false;
  std::string out_;
  std::vector<uint64_t> records_;
  std::vector<uint64_t> message_complete_;
  std::vector<McapChunkLayout> chunks_;
  std::vector<size_t> pending_messages_;  // messages in the open chunk/record
  uint64_t data_end_offset_ = 0, footer_offset_ = 0;

  // Open chunk.
  std::string chunk_;
  uint64_t chunk_start_ns_ = 0, chunk_end_ns_ = 0;
  bool chunk_has_messages_ = false;
  std::map<uint16_t, std::vector<std::pair<uint64_t, uint64_t>>> chunk_index_;

  // Summary material.
  std::vector<std::string> schema_records_, channel_records_;
  std::vector<std::string> chunk_index_records_;
  std::map<uint16_t, uint64_t> channel_counts_;
  uint64_t message_count_ = 0, start_ns_ = 0, end_ns_ = 0;
  uint32_t metadata_count_ = 0;
  uint16_t next_schema_id_ = 1, next_channel_id_ = 0;
};

// A message for WriteRosBagFolder.
struct McapTestMessage {
  std::string topic;
  uint32_t sequence = 0;
  uint64_t log_time_ns = 0;
  uint64_t publish_time_ns = 0;
  std::string data;
  std::string type = "evortho_test/msg/Blob";  // schema name
};

// Writes `messages` (in order) into `splits` files dir/<name>_<i>.mcap (about
// equal message counts each; each file declares the channels it uses, in its
// own id order) plus a rosbag2 metadata.yaml when `write_metadata`. Returns
// the file paths in order.
std::vector<std::string> WriteRosBagFolder(const std::string& dir, const std::string& name,
                                           const std::vector<McapTestMessage>& messages, int splits,
                                           const McapWriterOptions& options = {},
                                           bool write_metadata = true);

}  // namespace evortho::testing
