#include "tests/io/mcap_writer.h"

#include <libdeflate.h>
#include <lz4frame.h>
#include <zstd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace evortho::testing {
namespace {

const char kMagic[] = "\x89MCAP0\r\n";

template <typename T>
void Put(std::string* s, T v) {
  s->append(reinterpret_cast<const char*>(&v), sizeof(T));
}
void PutString(std::string* s, const std::string& v) {
  Put<uint32_t>(s, uint32_t(v.size()));
  s->append(v);
}
void PutStringMap(std::string* s, const std::map<std::string, std::string>& m) {
  std::string body;
  for (const auto& [k, v] : m) {
    PutString(&body, k);
    PutString(&body, v);
  }
  PutString(s, body);  // u32 byte length + entries
}
std::string RecordBytes(uint8_t opcode, const std::string& content) {
  std::string r(1, char(opcode));
  Put<uint64_t>(&r, content.size());
  return r + content;
}
uint32_t Crc32(const std::string& s) { return libdeflate_crc32(0, s.data(), s.size()); }

std::string Compress(const std::string& compression, const std::string& in) {
  if (compression.empty()) return in;
  if (compression == "zstd") {
    std::string out(ZSTD_compressBound(in.size()), '\0');
    const size_t n = ZSTD_compress(out.data(), out.size(), in.data(), in.size(), 3);
    if (ZSTD_isError(n)) throw std::runtime_error("zstd compression failed");
    out.resize(n);
    return out;
  }
  if (compression == "lz4") {
    LZ4F_preferences_t prefs{};
    std::string out(LZ4F_compressFrameBound(in.size(), &prefs), '\0');
    const size_t n = LZ4F_compressFrame(out.data(), out.size(), in.data(), in.size(), &prefs);
    if (LZ4F_isError(n)) throw std::runtime_error("lz4 compression failed");
    out.resize(n);
    return out;
  }
  throw std::runtime_error("test writer: unknown compression " + compression);
}

}  // namespace

McapWriter::McapWriter(std::string path, McapWriterOptions options)
    : path_(std::move(path)), options_(std::move(options)) {
  out_.assign(kMagic, 8);
  std::string header;
  PutString(&header, options_.profile);
  PutString(&header, "evortho test writer");
  Record(0x01, header);
}

McapWriter::~McapWriter() {
  if (!closed_) Close();
}

void McapWriter::Record(uint8_t opcode, const std::string& content) {
  records_.push_back(out_.size());
  out_ += RecordBytes(opcode, content);
}

// Schema/Channel/Message records go into the open chunk when chunked.
void McapWriter::ChunkRecord(uint8_t opcode, const std::string& content) {
  if (!options_.chunked) {
    Record(opcode, content);
    return;
  }
  chunk_ += RecordBytes(opcode, content);
}

uint16_t McapWriter::AddSchema(const std::string& name, const std::string& encoding,
                               const std::string& data) {
  const uint16_t id = next_schema_id_++;
  std::string c;
  Put<uint16_t>(&c, id);
  PutString(&c, name);
  PutString(&c, encoding);
  PutString(&c, data);  // u32-length-prefixed bytes
  ChunkRecord(0x03, c);
  schema_records_.push_back(RecordBytes(0x03, c));
  return id;
}

uint16_t McapWriter::AddChannel(uint16_t schema_id, const std::string& topic,
                                const std::string& message_encoding,
                                const std::map<std::string, std::string>& metadata) {
  const uint16_t id = next_channel_id_++;
  std::string c;
  Put<uint16_t>(&c, id);
  Put<uint16_t>(&c, schema_id);
  PutString(&c, topic);
  PutString(&c, message_encoding);
  PutStringMap(&c, metadata);
  ChunkRecord(0x04, c);
  channel_records_.push_back(RecordBytes(0x04, c));
  return id;
}

void McapWriter::AddMessage(uint16_t channel_id, uint32_t sequence, uint64_t log_time_ns,
                            uint64_t publish_time_ns, const std::string& data) {
  std::string c;
  Put<uint16_t>(&c, channel_id);
  Put<uint32_t>(&c, sequence);
  Put<uint64_t>(&c, log_time_ns);
  Put<uint64_t>(&c, publish_time_ns);
  c += data;
  const size_t index = message_complete_.size();
  message_complete_.push_back(0);
  if (message_count_ == 0 || log_time_ns < start_ns_) start_ns_ = log_time_ns;
  if (message_count_ == 0 || log_time_ns > end_ns_) end_ns_ = log_time_ns;
  ++message_count_;
  ++channel_counts_[channel_id];
  if (!options_.chunked) {
    Record(0x05, c);
    message_complete_[index] = out_.size();
    return;
  }
  if (!chunk_has_messages_ || log_time_ns < chunk_start_ns_) chunk_start_ns_ = log_time_ns;
  if (!chunk_has_messages_ || log_time_ns > chunk_end_ns_) chunk_end_ns_ = log_time_ns;
  chunk_has_messages_ = true;
  chunk_index_[channel_id].emplace_back(log_time_ns, chunk_.size());
  chunk_ += RecordBytes(0x05, c);
  pending_messages_.push_back(index);
  if (chunk_.size() >= options_.chunk_target_bytes) FlushChunk();
}

void McapWriter::AddMetadata(const std::string& name, const std::map<std::string, std::string>& m) {
  FlushChunk();
  std::string c;
  PutString(&c, name);
  PutStringMap(&c, m);
  Record(0x0C, c);
  ++metadata_count_;
}

void McapWriter::AddRecord(uint8_t opcode, const std::string& content) {
  FlushChunk();
  Record(opcode, content);
}

void McapWriter::FlushChunk() {
  if (!options_.chunked || chunk_.empty()) return;
  const std::string records = Compress(options_.compression, chunk_);
  std::string c;
  Put<uint64_t>(&c, chunk_has_messages_ ? chunk_start_ns_ : 0);
  Put<uint64_t>(&c, chunk_has_messages_ ? chunk_end_ns_ : 0);
  Put<uint64_t>(&c, chunk_.size());
  Put<uint32_t>(&c, options_.chunk_crc ? Crc32(chunk_) : 0);
  PutString(&c, options_.compression);
  Put<uint64_t>(&c, records.size());
  McapChunkLayout layout;
  layout.offset = out_.size();
  layout.records_offset = layout.offset + 9 + c.size();
  layout.records_size = records.size();
  c += records;
  Record(0x06, c);
  layout.length = out_.size() - layout.offset;
  chunks_.push_back(layout);
  for (size_t i : pending_messages_) message_complete_[i] = out_.size();
  pending_messages_.clear();

  // MessageIndex records, then the ChunkIndex for the summary.
  std::map<uint16_t, uint64_t> index_offsets;
  const uint64_t index_start = out_.size();
  if (options_.message_indexes) {
    for (const auto& [channel, entries] : chunk_index_) {
      std::string m, array;
      Put<uint16_t>(&m, channel);
      for (const auto& [t, off] : entries) {
        Put<uint64_t>(&array, t);
        Put<uint64_t>(&array, off);
      }
      PutString(&m, array);
      index_offsets[channel] = out_.size();
      Record(0x07, m);
    }
  }
  std::string ci;
  Put<uint64_t>(&ci, chunk_has_messages_ ? chunk_start_ns_ : 0);
  Put<uint64_t>(&ci, chunk_has_messages_ ? chunk_end_ns_ : 0);
  Put<uint64_t>(&ci, layout.offset);
  Put<uint64_t>(&ci, layout.length);
  std::string offsets;
  for (const auto& [channel, off] : index_offsets) {
    Put<uint16_t>(&offsets, channel);
    Put<uint64_t>(&offsets, off);
  }
  PutString(&ci, offsets);
  Put<uint64_t>(&ci, out_.size() - index_start);
  PutString(&ci, options_.compression);
  Put<uint64_t>(&ci, records.size());
  Put<uint64_t>(&ci, chunk_.size());
  chunk_index_records_.push_back(RecordBytes(0x08, ci));

  chunk_.clear();
  chunk_index_.clear();
  chunk_has_messages_ = false;
}

void McapWriter::WriteSummary() {
  const uint64_t summary_start = out_.size();
  std::vector<std::pair<uint8_t, std::pair<uint64_t, uint64_t>>> groups;
  auto group = [&](uint8_t opcode, const std::vector<std::string>& records) {
    if (records.empty()) return;
    const uint64_t start = out_.size();
    for (const std::string& r : records) {
      records_.push_back(out_.size());
      out_ += r;
    }
    groups.push_back({opcode, {start, out_.size() - start}});
  };
  group(0x03, schema_records_);
  group(0x04, channel_records_);
  group(0x08, chunk_index_records_);
  std::string st;
  Put<uint64_t>(&st, message_count_);
  Put<uint16_t>(&st, uint16_t(schema_records_.size()));
  Put<uint32_t>(&st, uint32_t(channel_records_.size()));
  Put<uint32_t>(&st, 0);  // attachments
  Put<uint32_t>(&st, metadata_count_);
  Put<uint32_t>(&st, uint32_t(chunks_.size()));
  Put<uint64_t>(&st, start_ns_);
  Put<uint64_t>(&st, end_ns_);
  std::string counts;
  for (const auto& [channel, n] : channel_counts_) {
    Put<uint16_t>(&counts, channel);
    Put<uint64_t>(&counts, n);
  }
  PutString(&st, counts);
  group(0x0B, {RecordBytes(0x0B, st)});
  const uint64_t summary_offset_start = out_.size();
  for (const auto& [opcode, range] : groups) {
    std::string so;
    Put<uint8_t>(&so, opcode);
    Put<uint64_t>(&so, range.first);
    Put<uint64_t>(&so, range.second);
    Record(0x0E, so);
  }
  footer_offset_ = out_.size();
  std::string f;
  Put<uint64_t>(&f, summary_start);
  Put<uint64_t>(&f, summary_offset_start);
  // The CRC covers the Footer's opcode, length (20) and first two fields.
  std::string footer(1, char(0x02));
  Put<uint64_t>(&footer, 20);
  footer += f;
  const uint32_t crc = libdeflate_crc32(
      libdeflate_crc32(0, out_.data() + summary_start, out_.size() - summary_start), footer.data(),
      footer.size());
  Put<uint32_t>(&f, crc);
  Record(0x02, f);
}

void McapWriter::Close() {
  if (closed_) return;
  closed_ = true;
  FlushChunk();
  data_end_offset_ = out_.size();
  std::string de;
  Put<uint32_t>(&de, 0);  // data section CRC not computed
  Record(0x0F, de);
  if (options_.summary) {
    WriteSummary();
  } else {
    footer_offset_ = out_.size();
    std::string f;
    Put<uint64_t>(&f, 0);
    Put<uint64_t>(&f, 0);
    Put<uint32_t>(&f, 0);
    Record(0x02, f);
  }
  out_.append(kMagic, 8);
  std::ofstream file(path_, std::ios::binary);
  file.write(out_.data(), std::streamsize(out_.size()));
  if (!file) throw std::runtime_error("test writer cannot write " + path_);
}

std::vector<std::string> WriteRosBagFolder(const std::string& dir, const std::string& name,
                                           const std::vector<McapTestMessage>& messages, int splits,
                                           const McapWriterOptions& options, bool write_metadata) {
  std::filesystem::create_directories(dir);
  std::vector<std::string> files, relative;
  std::map<std::string, uint64_t> topic_counts;
  std::map<std::string, std::string> topic_types;
  for (const McapTestMessage& m : messages) topic_types[m.topic] = m.type;
  std::ostringstream per_file;
  const size_t per_split = (messages.size() + splits - 1) / splits;
  for (int s = 0; s < splits; ++s) {
    const std::string file_name = name + "_" + std::to_string(s) + ".mcap";
    files.push_back(dir + "/" + file_name);
    relative.push_back(file_name);
    McapWriter w(files.back(), options);
    std::map<std::string, uint16_t> channel_of;
    const size_t begin = s * per_split;
    const size_t end = std::min(messages.size(), begin + per_split);
    // Declare channels in reverse order of first use so ids differ per file.
    std::vector<std::string> topics;
    for (size_t i = begin; i < end; ++i)
      if (std::find(topics.begin(), topics.end(), messages[i].topic) == topics.end())
        topics.push_back(messages[i].topic);
    std::map<std::string, std::string> type_of;
    for (size_t i = begin; i < end; ++i) type_of[messages[i].topic] = messages[i].type;
    std::map<std::string, uint16_t> schema_of;
    for (auto it = topics.rbegin(); it != topics.rend(); ++it) {
      const std::string& type = type_of[*it];
      if (!schema_of.count(type)) schema_of[type] = w.AddSchema(type, "ros2msg", "");
      channel_of[*it] = w.AddChannel(schema_of[type], *it, "cdr");
    }
    uint64_t first = 0, last = 0;
    for (size_t i = begin; i < end; ++i) {
      const McapTestMessage& m = messages[i];
      w.AddMessage(channel_of[m.topic], m.sequence, m.log_time_ns, m.publish_time_ns, m.data);
      ++topic_counts[m.topic];
      if (i == begin) first = m.log_time_ns;
      last = std::max(last, m.log_time_ns);
    }
    w.Close();
    per_file << "    - path: " << file_name << "\n"
             << "      starting_time:\n        nanoseconds_since_epoch: " << first
             << "\n      duration:\n        nanoseconds: " << (last - first)
             << "\n      message_count: " << (end - begin) << "\n";
  }
  if (!write_metadata) return files;
  const uint64_t t0 = messages.empty() ? 0 : messages.front().log_time_ns;
  const uint64_t t1 = messages.empty() ? 0 : messages.back().log_time_ns;
  std::ofstream y(dir + "/metadata.yaml");
  y << "rosbag2_bagfile_information:\n"
    << "  version: 5\n"
    << "  storage_identifier: mcap\n"
    << "  duration:\n    nanoseconds: " << (t1 - t0) << "\n"
    << "  starting_time:\n    nanoseconds_since_epoch: " << t0 << "\n"
    << "  message_count: " << messages.size() << "\n"
    << "  topics_with_message_count:\n";
  for (const auto& [topic, n] : topic_counts)
    y << "    - topic_metadata:\n"
      << "        name: " << topic << "\n"
      << "        type: " << topic_types[topic] << "\n"
      << "        serialization_format: cdr\n"
      << "        offered_qos_profiles: \"\"\n"
      << "      message_count: " << n << "\n";
  y << "  compression_format: \"\"\n"
    << "  compression_mode: \"\"\n"
    << "  relative_file_paths:\n";
  for (const std::string& r : relative) y << "    - " << r << "\n";
  y << "  files:\n"
    << per_file.str() << "  custom_data: ~\n"
    << "  ros_distro: humble\n";
  return files;
}

}  // namespace evortho::testing
