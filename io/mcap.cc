#include "io/mcap.h"

#include <fcntl.h>
#include <libdeflate.h>
#include <lz4frame.h>
#include <sys/stat.h>
#include <unistd.h>
#include <yaml-cpp/yaml.h>
#include <zstd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <utility>

#include "core/error.h"
#include "core/logging.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "the MCAP reader loads little-endian fields with memcpy");

namespace evortho {
namespace {

namespace fs = std::filesystem;

constexpr uint8_t kMagic[8] = {0x89, 'M', 'C', 'A', 'P', '0', '\r', '\n'};
constexpr uint64_t kMagicBytes = 8;
constexpr uint64_t kRecordHeadBytes = 9;  // u8 opcode + u64 length
constexpr uint64_t kFooterContentBytes = 20;
constexpr uint64_t kFooterRecordBytes = kRecordHeadBytes + kFooterContentBytes;
constexpr uint64_t kMessageFixedBytes = 2 + 4 + 8 + 8;

enum Opcode : uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kAttachment = 0x09,
  kAttachmentIndex = 0x0A,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

const char* OpcodeName(uint8_t op) {
  switch (op) {
    case kHeader:
      return "Header";
    case kFooter:
      return "Footer";
    case kSchema:
      return "Schema";
    case kChannel:
      return "Channel";
    case kMessage:
      return "Message";
    case kChunk:
      return "Chunk";
    case kMessageIndex:
      return "MessageIndex";
    case kChunkIndex:
      return "ChunkIndex";
    case kAttachment:
      return "Attachment";
    case kAttachmentIndex:
      return "AttachmentIndex";
    case kStatistics:
      return "Statistics";
    case kMetadata:
      return "Metadata";
    case kMetadataIndex:
      return "MetadataIndex";
    case kSummaryOffset:
      return "SummaryOffset";
    case kDataEnd:
      return "DataEnd";
    default:
      return "unknown";
  }
}

// "Channel record at byte 123" (the field of an evortho::Error).
std::string RecordAt(uint8_t op, uint64_t offset) {
  return Str() << OpcodeName(op) << " record (opcode 0x" << std::hex << int(op) << std::dec
               << ") at byte " << offset;
}

// Thrown by Cursor when a field runs past its record; rethrown as
// evortho::Error with the file and record named.
struct Malformed {
  std::string what;
};

// Bounds-checked little-endian reads from one record's bytes.
class Cursor {
 public:
  Cursor(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}
  size_t remaining() const { return size_t(end_ - p_); }
  const uint8_t* position() const { return p_; }

  uint8_t U8(const char* name) { return Load<uint8_t>(name); }
  uint16_t U16(const char* name) { return Load<uint16_t>(name); }
  uint32_t U32(const char* name) { return Load<uint32_t>(name); }
  uint64_t U64(const char* name) { return Load<uint64_t>(name); }

  const uint8_t* Bytes(uint64_t n, const char* name) {
    Need(n, name);
    const uint8_t* out = p_;
    p_ += n;
    return out;
  }
  std::string String(const char* name) {
    const uint32_t n = U32(name);
    return std::string(reinterpret_cast<const char*>(Bytes(n, name)), n);
  }
  // The u32-byte-length-prefixed body of a map or array.
  Cursor Prefixed(const char* name) {
    const uint32_t n = U32(name);
    return Cursor(Bytes(n, name), n);
  }

 private:
  template <typename T>
  T Load(const char* name) {
    Need(sizeof(T), name);
    T v;
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  void Need(uint64_t n, const char* name) const {
    if (n > remaining())
      throw Malformed{Str() << "field '" << name << "' (" << n
                            << " bytes) runs past the end of the record (" << remaining()
                            << " bytes left)"};
  }
  const uint8_t* p_;
  const uint8_t* end_;
};

std::map<std::string, std::string> ReadStringMap(Cursor* c, const char* name) {
  Cursor m = c->Prefixed(name);
  std::map<std::string, std::string> out;
  while (m.remaining() > 0) {
    std::string key = m.String(name);
    out[key] = m.String(name);
  }
  return out;
}

McapSchema ParseSchema(Cursor c) {
  McapSchema s;
  s.id = c.U16("id");
  s.name = c.String("name");
  s.encoding = c.String("encoding");
  const uint32_t n = c.U32("data");
  s.data.assign(reinterpret_cast<const char*>(c.Bytes(n, "data")), n);
  return s;
}

McapChannel ParseChannel(Cursor c) {
  McapChannel ch;
  ch.id = c.U16("id");
  ch.schema_id = c.U16("schema_id");
  ch.topic = c.String("topic");
  ch.message_encoding = c.String("message_encoding");
  ch.metadata = ReadStringMap(&c, "metadata");
  return ch;
}

McapChunkInfo ParseChunkIndex(Cursor c) {
  McapChunkInfo info;
  info.message_start_time_ns = c.U64("message_start_time");
  info.message_end_time_ns = c.U64("message_end_time");
  info.offset = c.U64("chunk_start_offset");
  info.length = c.U64("chunk_length");
  Cursor offsets = c.Prefixed("message_index_offsets");
  while (offsets.remaining() > 0) {
    info.channel_ids.push_back(offsets.U16("message_index_offsets"));
    offsets.U64("message_index_offsets");
  }
  c.U64("message_index_length");
  info.compression = c.String("compression");
  info.compressed_size = c.U64("compressed_size");
  info.uncompressed_size = c.U64("uncompressed_size");
  return info;
}

struct Statistics {
  uint64_t message_count = 0;
  uint32_t chunk_count = 0;
  uint64_t start_time_ns = 0;
  uint64_t end_time_ns = 0;
  std::map<uint16_t, uint64_t> channel_message_counts;
};

Statistics ParseStatistics(Cursor c) {
  Statistics s;
  s.message_count = c.U64("message_count");
  c.U16("schema_count");
  c.U32("channel_count");
  c.U32("attachment_count");
  c.U32("metadata_count");
  s.chunk_count = c.U32("chunk_count");
  s.start_time_ns = c.U64("message_start_time");
  s.end_time_ns = c.U64("message_end_time");
  Cursor counts = c.Prefixed("channel_message_counts");
  while (counts.remaining() > 0) {
    const uint16_t id = counts.U16("channel_message_counts");
    s.channel_message_counts[id] = counts.U64("channel_message_counts");
  }
  return s;
}

// The fixed fields of a Chunk record and where its records bytes lie.
struct ChunkHead {
  uint64_t uncompressed_size = 0;
  uint32_t uncompressed_crc = 0;
  std::string compression;
  const uint8_t* records = nullptr;
  uint64_t records_size = 0;
};

ChunkHead ParseChunkHead(Cursor c) {
  ChunkHead h;
  c.U64("message_start_time");
  c.U64("message_end_time");
  h.uncompressed_size = c.U64("uncompressed_size");
  h.uncompressed_crc = c.U32("uncompressed_crc");
  h.compression = c.String("compression");
  h.records_size = c.U64("records");
  h.records = c.Bytes(h.records_size, "records");
  return h;
}

// Positional reads through a 1 MiB buffer (pread: forward scans and random
// access share the file without disturbing each other's position).
class PositionalFile {
 public:
  explicit PositionalFile(const std::string& path) : path_(path) {
    fd_ = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd_ < 0) throw Error(Str() << "cannot open: " << std::strerror(errno), path);
    struct stat st;
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode)) {
      ::close(fd_);
      throw Error("not a regular file", path);
    }
    size_ = uint64_t(st.st_size);
  }
  ~PositionalFile() { ::close(fd_); }
  PositionalFile(const PositionalFile&) = delete;
  PositionalFile& operator=(const PositionalFile&) = delete;

  uint64_t size() const { return size_; }

  // Copies n bytes at `offset` into dst; false when the file ends first.
  bool Read(uint64_t offset, void* dst, size_t n) {
    if (offset > size_ || n > size_ - offset) return false;
    if (offset >= buf_offset_ && offset + n <= buf_offset_ + buf_size_) {
      std::memcpy(dst, buf_.data() + (offset - buf_offset_), n);
      return true;
    }
    if (n >= kBufferBytes / 4) {  // large: straight into the destination
      PreadFully(offset, dst, n);
      return true;
    }
    if (buf_.size() < kBufferBytes)
      buf_.resize(size_t(std::min<uint64_t>(kBufferBytes, size_)));  // small file: small buffer
    buf_size_ = size_t(std::min<uint64_t>(kBufferBytes, size_ - offset));
    buf_offset_ = offset;
    PreadFully(offset, buf_.data(), buf_size_);
    std::memcpy(dst, buf_.data(), n);
    return true;
  }

 private:
  static constexpr size_t kBufferBytes = size_t{1} << 20;

  void PreadFully(uint64_t offset, void* dst, size_t n) {
    auto* out = static_cast<uint8_t*>(dst);
    while (n > 0) {
      const ssize_t got = ::pread(fd_, out, n, off_t(offset));
      if (got < 0 && errno == EINTR) continue;
      if (got <= 0) {
        buf_size_ = 0;
        throw Error(Str() << "read failed at byte " << offset << ": "
                          << (got < 0 ? std::strerror(errno) : "end of file"),
                    path_);
      }
      out += got;
      offset += uint64_t(got);
      n -= size_t(got);
    }
  }

  std::string path_;
  int fd_ = -1;
  uint64_t size_ = 0;
  std::vector<uint8_t> buf_;
  uint64_t buf_offset_ = 0;
  size_t buf_size_ = 0;
};

// Memoised per-channel filter decisions for one scan (channels may be
// declared while scanning, so the cache is reset when one is).
class FilterCache {
 public:
  FilterCache(const McapFilter& filter, const std::map<uint16_t, McapChannel>& channels)
      : filter_(filter), channels_(channels) {
    if (!filter.empty()) state_.assign(65536, -1);
  }
  bool Wants(uint16_t channel_id) {
    if (filter_.empty()) return true;
    int8_t& s = state_[channel_id];
    if (s < 0) s = Decide(channel_id) ? 1 : 0;
    return s == 1;
  }
  void Forget(uint16_t channel_id) {
    if (!state_.empty()) state_[channel_id] = -1;
  }

 private:
  bool Decide(uint16_t channel_id) const {
    if (!filter_.channel_ids.empty() && !filter_.channel_ids.count(channel_id)) return false;
    if (filter_.topics.empty()) return true;
    auto it = channels_.find(channel_id);
    return it != channels_.end() && filter_.topics.count(it->second.topic);
  }
  const McapFilter& filter_;
  const std::map<uint16_t, McapChannel>& channels_;
  std::vector<int8_t> state_;
};

// Where messages go during one scan or random read.
struct Delivery {
  const std::function<bool(const McapMessageView&)>& fn;
  FilterCache filter;
  uint64_t delivered = 0;
};

void GrowTo(std::vector<uint8_t>* buf, uint64_t n) {
  if (buf->size() < n) buf->resize(size_t(n));
}

}  // namespace

bool McapReaderOptions::Check(std::string* error) const {
  if (max_record_bytes < 1024) {
    if (error) *error = "max_record_bytes must be >= 1024";
    return false;
  }
  return true;
}

bool McapMultiScanSummary::truncated() const {
  for (const McapScanSummary& f : files)
    if (f.truncated) return true;
  return false;
}

struct McapReader::Impl {
  Impl(const std::string& p, const McapReaderOptions& o) : path(p), options(o), file(p) {}
  ~Impl() {
    ZSTD_freeDCtx(zstd);
    if (lz4) LZ4F_freeDecompressionContext(lz4);
  }

  void ReadHeader();
  void ReadSummary();
  bool ParseSummary(const uint8_t* data, size_t size, uint64_t base);
  const uint8_t* LoadBody(uint64_t offset, uint64_t length, std::vector<uint8_t>* buf,
                          uint8_t opcode);
  const uint8_t* DecodeChunk(const ChunkHead& h, std::vector<uint8_t>* out,
                             const std::string& where);
  void Decompress(const ChunkHead& h, std::vector<uint8_t>* out, const std::string& where);
  bool WalkChunk(const uint8_t* records, uint64_t size, uint64_t chunk_offset,
                 const std::string& where, Delivery* d);
  bool DeliverMessage(const uint8_t* body, uint64_t size, uint64_t chunk_offset, Delivery* d);
  void AddChannel(McapChannel ch, FilterCache* cache);
  void ParseMetadata(Cursor c);
  bool ChunkUnwanted(uint64_t offset, FilterCache* cache) const;
  void Warn(const std::string& message) const;

  std::string path;
  McapReaderOptions options;
  PositionalFile file;
  std::string profile, library;
  bool header_complete = false;
  uint64_t data_start = kMagicBytes;  // first record after the Header
  bool tail_valid = false;            // Footer + trailing magic present
  bool has_summary = false;
  bool has_statistics = false;
  Statistics statistics;

  std::map<uint16_t, McapSchema> schemas;
  std::map<uint16_t, McapChannel> channels;
  std::vector<McapChunkInfo> chunk_indexes;
  std::map<uint64_t, size_t> chunk_index_at;  // chunk offset -> index
  std::map<std::string, std::map<std::string, std::string>> metadata;

  // Reused across records/chunks; separate sets for random access so that
  // ReadMessagesAt() can run inside a ForEachMessage() callback.
  std::vector<uint8_t> scan_body, scan_chunk, random_body, random_chunk;
  ZSTD_DCtx* zstd = nullptr;
  LZ4F_dctx* lz4 = nullptr;
};

void McapReader::Impl::Warn(const std::string& message) const {
  LogWarning("mcap", Str() << path << ": " << message);
}

void McapReader::Impl::ReadHeader() {
  uint8_t magic[kMagicBytes];
  if (!file.Read(0, magic, kMagicBytes) || std::memcmp(magic, kMagic, kMagicBytes) != 0)
    throw Error("not an MCAP file (no \\x89MCAP0\\r\\n magic)", path);
  uint8_t head[kRecordHeadBytes];
  if (!file.Read(kMagicBytes, head, kRecordHeadBytes)) return;  // truncated
  if (head[0] != kHeader)
    throw Error("the first record is not a Header", path, RecordAt(head[0], kMagicBytes));
  uint64_t length;
  std::memcpy(&length, head + 1, 8);
  if (length > file.size() - kMagicBytes - kRecordHeadBytes) return;
  const uint8_t* body = LoadBody(kMagicBytes, length, &scan_body, kHeader);
  try {
    Cursor c(body, length);
    profile = c.String("profile");
    library = c.String("library");
  } catch (const Malformed& e) {
    throw Error(e.what, path, RecordAt(kHeader, kMagicBytes));
  }
  header_complete = true;
  data_start = kMagicBytes + kRecordHeadBytes + length;
}

// Reads the Footer and, when it points to one, the summary section. A bad
// summary is only a warning: the data section can still be scanned.
void McapReader::Impl::ReadSummary() {
  const uint64_t size = file.size();
  if (!header_complete || size < data_start + kFooterRecordBytes + kMagicBytes) return;
  const uint64_t footer_at = size - kMagicBytes - kFooterRecordBytes;
  uint8_t tail[kFooterRecordBytes + kMagicBytes];
  file.Read(footer_at, tail, sizeof(tail));
  Cursor c(tail, sizeof(tail));
  const uint8_t op = c.U8("opcode");
  const uint64_t length = c.U64("length");
  if (op != kFooter || length != kFooterContentBytes ||
      std::memcmp(tail + kFooterRecordBytes, kMagic, kMagicBytes) != 0)
    return;
  tail_valid = true;
  const uint64_t summary_start = c.U64("summary_start");
  c.U64("summary_offset_start");
  const uint32_t summary_crc = c.U32("summary_crc");
  if (!options.use_summary || summary_start == 0) return;
  if (summary_start < data_start || summary_start > footer_at ||
      footer_at - summary_start > options.max_record_bytes) {
    Warn(Str() << "Footer summary_start " << summary_start
               << " is out of range; ignoring the summary");
    return;
  }
  // The summary CRC covers the summary up to the Footer's summary_crc field.
  const uint64_t crc_bytes = footer_at - summary_start + kRecordHeadBytes + 16;
  std::vector<uint8_t> blob(crc_bytes);
  file.Read(summary_start, blob.data(), blob.size());
  if (summary_crc != 0 && options.check_crc &&
      libdeflate_crc32(0, blob.data(), blob.size()) != summary_crc) {
    Warn("summary CRC32 mismatch; ignoring the summary");
    return;
  }
  if (!ParseSummary(blob.data(), footer_at - summary_start, summary_start)) {
    schemas.clear();
    channels.clear();
    chunk_indexes.clear();
    chunk_index_at.clear();
    has_statistics = false;
    return;
  }
  has_summary = true;
}

bool McapReader::Impl::ParseSummary(const uint8_t* data, size_t size, uint64_t base) {
  Cursor c(data, size);
  while (c.remaining() > 0) {
    const uint64_t at = base + uint64_t(c.position() - data);
    uint8_t op = 0;
    try {
      op = c.U8("opcode");
      const uint64_t length = c.U64("length");
      Cursor body(c.Bytes(length, "record"), size_t(length));
      if (op == kSchema) {
        McapSchema s = ParseSchema(body);
        if (s.id != 0) schemas[s.id] = std::move(s);
      } else if (op == kChannel) {
        McapChannel ch = ParseChannel(body);
        channels[ch.id] = std::move(ch);
      } else if (op == kChunkIndex) {
        McapChunkInfo info = ParseChunkIndex(body);
        chunk_index_at[info.offset] = chunk_indexes.size();
        chunk_indexes.push_back(std::move(info));
      } else if (op == kStatistics) {
        statistics = ParseStatistics(body);
        has_statistics = true;
      }
    } catch (const Malformed& e) {
      Warn(Str() << "summary " << RecordAt(op, at) << ": " << e.what << "; ignoring the summary");
      return false;
    }
  }
  return true;
}

// The content of the record at `offset` (after its 9-byte head), read into
// `buf`. The caller has checked that the record lies within the file.
const uint8_t* McapReader::Impl::LoadBody(uint64_t offset, uint64_t length,
                                          std::vector<uint8_t>* buf, uint8_t opcode) {
  if (length > options.max_record_bytes)
    throw Error(Str() << "record of " << length << " bytes exceeds max_record_bytes ("
                      << options.max_record_bytes << ")",
                path, RecordAt(opcode, offset));
  GrowTo(buf, std::max<uint64_t>(length, 1));
  if (!file.Read(offset + kRecordHeadBytes, buf->data(), size_t(length)))
    throw Error("record runs past the end of the file", path, RecordAt(opcode, offset));
  return buf->data();
}

// Decodes a zstd or lz4 chunk into `out`. Sizes are checked against the
// compressed data before allocating (corrupt sizes must not allocate GBs).
void McapReader::Impl::Decompress(const ChunkHead& h, std::vector<uint8_t>* out,
                                  const std::string& where) {
  const size_t n = size_t(h.uncompressed_size);
  if (h.compression == "zstd") {
    const unsigned long long declared = ZSTD_getFrameContentSize(h.records, h.records_size);
    if (declared == ZSTD_CONTENTSIZE_ERROR)
      throw Error("zstd data is not a valid frame", path, where);
    if (declared != ZSTD_CONTENTSIZE_UNKNOWN && declared != n)
      throw Error(Str() << "zstd frame holds " << declared << " bytes, chunk declares " << n, path,
                  where);
    GrowTo(out, std::max<uint64_t>(n, 1));
    uint8_t* dst = out->data();
    if (!zstd) zstd = ZSTD_createDCtx();
    const size_t got = ZSTD_decompressDCtx(zstd, dst, n, h.records, h.records_size);
    if (ZSTD_isError(got))
      throw Error(Str() << "zstd decompression failed: " << ZSTD_getErrorName(got), path, where);
    if (got != n)
      throw Error(Str() << "zstd gave " << got << " bytes, chunk declares " << n, path, where);
    return;
  }
  // lz4: the LZ4 frame format (one or more frames). LZ4 cannot expand more
  // than ~255x, which bounds a corrupt declared size.
  if (n / 255 > h.records_size + 64)
    throw Error(Str() << "chunk declares " << n << " uncompressed bytes from " << h.records_size
                      << " lz4 bytes: impossible",
                path, where);
  GrowTo(out, std::max<uint64_t>(n, 1));
  uint8_t* dst = out->data();
  if (!lz4 && LZ4F_isError(LZ4F_createDecompressionContext(&lz4, LZ4F_VERSION)))
    throw Error("cannot create an LZ4 decompression context", path, where);
  LZ4F_resetDecompressionContext(lz4);
  size_t in_done = 0, out_done = 0, hint = 1;
  while (in_done < h.records_size) {  // a new frame may follow a finished one
    size_t in_size = size_t(h.records_size) - in_done;
    size_t out_size = n - out_done;
    hint = LZ4F_decompress(lz4, dst + out_done, &out_size, h.records + in_done, &in_size, nullptr);
    if (LZ4F_isError(hint))
      throw Error(Str() << "lz4 decompression failed: " << LZ4F_getErrorName(hint), path, where);
    in_done += in_size;
    out_done += out_size;
    if (in_size == 0 && out_size == 0) break;  // output full, input left
  }
  if (hint != 0 || out_done != n)
    throw Error(Str() << "lz4 data does not decode to the declared " << n << " bytes (got "
                      << out_done << ")",
                path, where);
}

// The uncompressed records of a chunk: the stored bytes themselves when
// uncompressed, else decoded into `out`. Checks the CRC32.
const uint8_t* McapReader::Impl::DecodeChunk(const ChunkHead& h, std::vector<uint8_t>* out,
                                             const std::string& where) {
  const uint8_t* records = h.records;
  if (h.compression.empty()) {
    if (h.uncompressed_size != h.records_size)
      throw Error(Str() << "uncompressed chunk declares " << h.uncompressed_size
                        << " bytes but holds " << h.records_size,
                  path, where);
  } else if (h.compression == "zstd" || h.compression == "lz4") {
    if (h.uncompressed_size > options.max_record_bytes)
      throw Error(Str() << "chunk declares " << h.uncompressed_size
                        << " uncompressed bytes, above max_record_bytes",
                  path, where);
    Decompress(h, out, where);
    records = out->data();
  } else {
    throw Error(
        "unsupported chunk compression '" + h.compression + "' (supported: zstd, lz4, none)", path,
        where);
  }
  if (options.check_crc && h.uncompressed_crc != 0) {
    const uint32_t crc = libdeflate_crc32(0, records, size_t(h.uncompressed_size));
    if (crc != h.uncompressed_crc)
      throw Error(Str() << "chunk CRC32 mismatch (stored 0x" << std::hex << h.uncompressed_crc
                        << ", computed 0x" << crc << "): corrupt data",
                  path, where);
  }
  return records;
}

void McapReader::Impl::AddChannel(McapChannel ch, FilterCache* cache) {
  const uint16_t id = ch.id;
  channels[id] = std::move(ch);
  if (cache) cache->Forget(id);
}

void McapReader::Impl::ParseMetadata(Cursor c) {
  std::string name = c.String("name");
  metadata[name] = ReadStringMap(&c, "metadata");
}

bool McapReader::Impl::DeliverMessage(const uint8_t* body, uint64_t size, uint64_t chunk_offset,
                                      Delivery* d) {
  if (size < kMessageFixedBytes)
    throw Malformed{Str() << "Message record of " << size
                          << " bytes is shorter than its fixed fields"};
  McapMessageView v;
  std::memcpy(&v.channel_id, body, 2);
  if (!d->filter.Wants(v.channel_id)) return true;
  std::memcpy(&v.sequence, body + 2, 4);
  std::memcpy(&v.log_time_ns, body + 6, 8);
  std::memcpy(&v.publish_time_ns, body + 14, 8);
  v.data = body + kMessageFixedBytes;
  v.size = size_t(size - kMessageFixedBytes);
  v.chunk_offset = chunk_offset;
  auto it = channels.find(v.channel_id);
  v.channel = it == channels.end() ? nullptr : &it->second;
  ++d->delivered;
  return d->fn(v);
}

// Walks the records inside one uncompressed chunk; false when fn said stop.
bool McapReader::Impl::WalkChunk(const uint8_t* records, uint64_t size, uint64_t chunk_offset,
                                 const std::string& where, Delivery* d) {
  Cursor c(records, size_t(size));
  while (c.remaining() > 0) {
    const uint64_t at = uint64_t(c.position() - records);
    uint8_t op = 0;
    try {
      op = c.U8("opcode");
      const uint64_t length = c.U64("length");
      const uint8_t* body = c.Bytes(length, "record");
      if (op == kMessage) {
        if (!DeliverMessage(body, length, chunk_offset, d)) return false;
      } else if (op == kSchema) {
        McapSchema s = ParseSchema(Cursor(body, size_t(length)));
        if (s.id != 0) schemas[s.id] = std::move(s);
      } else if (op == kChannel) {
        AddChannel(ParseChannel(Cursor(body, size_t(length))), &d->filter);
      }  // other records are not allowed in chunks; skip them
    } catch (const Malformed& e) {
      throw Error(e.what, path,
                  Str() << where << ", " << OpcodeName(op) << " record at chunk byte " << at);
    }
  }
  return true;
}

bool McapReader::Impl::ChunkUnwanted(uint64_t offset, FilterCache* cache) const {
  if (!options.skip_unwanted_chunks) return false;
  auto it = chunk_index_at.find(offset);
  if (it == chunk_index_at.end()) return false;
  const McapChunkInfo& info = chunk_indexes[it->second];
  if (info.channel_ids.empty()) return false;  // no message index: unknown
  for (uint16_t id : info.channel_ids)
    if (cache->Wants(id)) return false;
  return true;
}

McapReader::McapReader(const std::string& path, const McapReaderOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw Error(error, path, "McapReaderOptions");
  impl_ = std::make_unique<Impl>(path, options);
  impl_->ReadHeader();
  impl_->ReadSummary();
}

McapReader::~McapReader() = default;

const std::string& McapReader::path() const { return impl_->path; }
uint64_t McapReader::file_size_bytes() const { return impl_->file.size(); }
const std::string& McapReader::profile() const { return impl_->profile; }
const std::string& McapReader::library() const { return impl_->library; }
bool McapReader::has_summary() const { return impl_->has_summary; }
const std::map<uint16_t, McapSchema>& McapReader::schemas() const { return impl_->schemas; }
const std::map<uint16_t, McapChannel>& McapReader::channels() const { return impl_->channels; }
const std::vector<McapChunkInfo>& McapReader::chunk_indexes() const { return impl_->chunk_indexes; }
const std::map<std::string, std::map<std::string, std::string>>& McapReader::metadata() const {
  return impl_->metadata;
}

McapScanSummary McapReader::ForEachMessage(const std::function<bool(const McapMessageView&)>& fn,
                                           const McapFilter& filter) {
  Impl& m = *impl_;
  McapScanSummary s;
  Delivery d{fn, FilterCache(filter, m.channels)};
  const uint64_t size = m.file.size();
  uint64_t pos = m.header_complete ? m.data_start : kMagicBytes;
  uint64_t chunk_number = 0;
  auto finish = [&](bool truncated) {
    s.messages_delivered = d.delivered;
    s.truncated = truncated;
    if (truncated) {
      s.stopped_at_byte = pos;
      m.Warn(Str() << "file ends inside the record at byte " << pos << " of " << size
                   << " (truncated recording?); read " << d.delivered << " messages before it");
    }
    return s;
  };
  if (!m.header_complete) return finish(true);
  for (uint64_t record_number = 0;; ++record_number) {
    if (record_number % 4096 == 0) ThrowIfCancelled();
    uint8_t head[kRecordHeadBytes];
    uint64_t length = 0;
    const bool have_head = m.file.Read(pos, head, kRecordHeadBytes);
    if (have_head) std::memcpy(&length, head + 1, 8);
    if (!have_head || length > size - pos - kRecordHeadBytes) {
      if (m.tail_valid && have_head)
        throw Error(Str() << "record length " << length << " runs past the end of the file", m.path,
                    RecordAt(head[0], pos));
      return finish(true);
    }
    const uint8_t op = head[0];
    const uint64_t next = pos + kRecordHeadBytes + length;
    if (op == kFooter) {
      uint8_t magic[kMagicBytes];
      pos = next;
      if (!m.file.Read(next, magic, kMagicBytes)) return finish(true);
      if (std::memcmp(magic, kMagic, kMagicBytes) != 0)
        throw Error("no MCAP magic after the Footer", m.path, Str() << "byte " << next);
      s.reached_footer = true;
      return finish(false);
    }
    if (op == kChunk) {
      const std::string where = Str() << "chunk " << chunk_number << " at byte " << pos;
      ++chunk_number;
      if (!filter.empty() && m.ChunkUnwanted(pos, &d.filter)) {
        ++s.chunks_skipped;
      } else {
        const uint8_t* body = m.LoadBody(pos, length, &m.scan_body, op);
        ChunkHead h;
        try {
          h = ParseChunkHead(Cursor(body, size_t(length)));
        } catch (const Malformed& e) {
          throw Error(e.what, m.path, where);
        }
        const uint8_t* records = m.DecodeChunk(h, &m.scan_chunk, where);
        ++s.chunks_read;
        if (!m.WalkChunk(records, h.uncompressed_size, pos, where, &d)) {
          s.stopped_by_callback = true;
          return finish(false);
        }
      }
    } else if (op == kMessage || op == kSchema || op == kChannel || op == kMetadata) {
      const uint8_t* body = m.LoadBody(pos, length, &m.scan_body, op);
      try {
        Cursor c(body, size_t(length));
        if (op == kMessage) {
          if (!m.DeliverMessage(body, length, pos, &d)) {
            s.stopped_by_callback = true;
            return finish(false);
          }
        } else if (op == kSchema) {
          McapSchema schema = ParseSchema(c);
          if (schema.id != 0) m.schemas[schema.id] = std::move(schema);
        } else if (op == kChannel) {
          m.AddChannel(ParseChannel(c), &d.filter);
        } else {
          m.ParseMetadata(c);
        }
      } catch (const Malformed& e) {
        throw Error(e.what, m.path, RecordAt(op, pos));
      }
    }  // everything else (indexes, attachments, unknown opcodes): skipped
    pos = next;
  }
}

void McapReader::ReadMessagesAt(uint64_t chunk_offset,
                                const std::function<bool(const McapMessageView&)>& fn,
                                const McapFilter& filter) {
  Impl& m = *impl_;
  const std::string where = Str() << "record at byte " << chunk_offset;
  uint8_t head[kRecordHeadBytes];
  if (chunk_offset < m.data_start || !m.file.Read(chunk_offset, head, kRecordHeadBytes))
    throw Error("no record at this offset", m.path, where);
  uint64_t length;
  std::memcpy(&length, head + 1, 8);
  if (length > m.file.size() - chunk_offset - kRecordHeadBytes)
    throw Error("record runs past the end of the file", m.path, where);
  if (head[0] != kChunk && head[0] != kMessage)
    throw Error(Str() << "expected a Chunk or Message record, found " << OpcodeName(head[0]),
                m.path, where);
  Delivery d{fn, FilterCache(filter, m.channels)};
  const uint8_t* body = m.LoadBody(chunk_offset, length, &m.random_body, head[0]);
  if (head[0] == kMessage) {
    try {
      m.DeliverMessage(body, length, chunk_offset, &d);
    } catch (const Malformed& e) {
      throw Error(e.what, m.path, RecordAt(kMessage, chunk_offset));
    }
    return;
  }
  const std::string chunk_where = Str() << "chunk at byte " << chunk_offset;
  ChunkHead h;
  try {
    h = ParseChunkHead(Cursor(body, size_t(length)));
  } catch (const Malformed& e) {
    throw Error(e.what, m.path, chunk_where);
  }
  const uint8_t* records = m.DecodeChunk(h, &m.random_chunk, chunk_where);
  m.WalkChunk(records, h.uncompressed_size, chunk_offset, chunk_where, &d);
}

McapDescription McapReader::Describe() {
  Impl& m = *impl_;
  McapDescription out;
  if (m.has_summary && m.has_statistics && !m.statistics.channel_message_counts.empty()) {
    out.from_summary = true;
    out.message_count = m.statistics.message_count;
    out.start_time_ns = m.statistics.start_time_ns;
    out.end_time_ns = m.statistics.end_time_ns;
    out.chunk_count = m.statistics.chunk_count;
    for (const auto& [id, count] : m.statistics.channel_message_counts) {
      McapChannelStats& c = out.channels[id];
      c.message_count = count;
      bool seen = false;
      for (const McapChunkInfo& info : m.chunk_indexes) {
        if (std::find(info.channel_ids.begin(), info.channel_ids.end(), id) ==
            info.channel_ids.end())
          continue;
        c.start_time_ns = seen ? std::min(c.start_time_ns, info.message_start_time_ns)
                               : info.message_start_time_ns;
        c.end_time_ns = std::max(c.end_time_ns, info.message_end_time_ns);
        seen = true;
      }
      if (!seen) {
        c.start_time_ns = out.start_time_ns;
        c.end_time_ns = out.end_time_ns;
      }
    }
    return out;
  }
  out.scan = ForEachMessage([&](const McapMessageView& v) {
    McapChannelStats& c = out.channels[v.channel_id];
    if (c.message_count == 0 || v.log_time_ns < c.start_time_ns) c.start_time_ns = v.log_time_ns;
    c.end_time_ns = std::max(c.end_time_ns, v.log_time_ns);
    ++c.message_count;
    if (out.message_count == 0 || v.log_time_ns < out.start_time_ns)
      out.start_time_ns = v.log_time_ns;
    out.end_time_ns = std::max(out.end_time_ns, v.log_time_ns);
    ++out.message_count;
    return true;
  });
  out.chunk_count = out.scan.chunks_read;
  return out;
}

bool LooksLikeMcap(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[kMagicBytes];
  if (!in.read(magic, kMagicBytes)) return false;
  return std::memcmp(magic, kMagic, kMagicBytes) == 0;
}

namespace {

bool HasMcapFiles(const fs::path& dir) {
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec))
    if (e.path().extension() == ".mcap" && e.is_regular_file(ec)) return true;
  return false;
}

// The *.mcap files of a folder by trailing _N number (then by name).
std::vector<std::string> McapFilesBySplitNumber(const fs::path& dir) {
  std::vector<std::pair<uint64_t, std::string>> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (e.path().extension() != ".mcap" || !e.is_regular_file(ec)) continue;
    const std::string stem = e.path().stem().string();
    const size_t us = stem.find_last_of('_');
    uint64_t number = 0;
    const std::string digits = us == std::string::npos ? "" : stem.substr(us + 1);
    if (!digits.empty() && digits.size() < 19 &&
        std::all_of(digits.begin(), digits.end(),
                    [](unsigned char ch) { return std::isdigit(ch) != 0; }))
      number = std::stoull(digits);
    files.emplace_back(number, e.path().string());
  }
  std::sort(files.begin(), files.end());
  std::vector<std::string> out;
  for (auto& f : files) out.push_back(std::move(f.second));
  return out;
}

// Files named by metadata.yaml (empty when it names none that exist).
std::vector<std::string> FilesFromMetadata(const fs::path& dir, const std::string& yaml_path) {
  YAML::Node info;
  try {
    info = YAML::LoadFile(yaml_path)["rosbag2_bagfile_information"];
  } catch (const YAML::Exception& e) {
    throw Error(Str() << "cannot parse: " << e.what(), yaml_path);
  }
  if (!info || !info.IsMap())
    throw Error("no rosbag2_bagfile_information map", yaml_path, "rosbag2_bagfile_information");
  try {
    if (info["storage_identifier"]) {
      const std::string storage = info["storage_identifier"].as<std::string>();
      if (storage != "mcap")
        throw Error("storage '" + storage + "' is not supported (only mcap bags are read)",
                    yaml_path, "storage_identifier");
    }
    std::vector<std::string> out;
    const YAML::Node paths = info["relative_file_paths"];
    if (!paths || !paths.IsSequence()) return out;
    for (const YAML::Node& p : paths) {
      const std::string name = p.as<std::string>();
      if (fs::path(name).extension() != ".mcap")
        throw Error("split file '" + name +
                        "' is not a plain .mcap (file-compressed bags are "
                        "not supported; decompress it first)",
                    yaml_path, "relative_file_paths");
      const fs::path file = dir / name;
      if (!fs::exists(file)) {
        LogWarning("mcap", Str() << yaml_path << ": listed split file " << file.string()
                                 << " is missing; skipped");
        continue;
      }
      out.push_back(file.string());
    }
    return out;
  } catch (const YAML::Exception& e) {
    throw Error(Str() << "bad value: " << e.what(), yaml_path, "rosbag2_bagfile_information");
  }
}

}  // namespace

bool IsRosBagFolder(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return false;
  return fs::exists(fs::path(dir) / "metadata.yaml", ec) || HasMcapFiles(dir);
}

std::vector<std::string> RosBagMcapFiles(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error("not a folder", dir);
  const fs::path yaml = fs::path(dir) / "metadata.yaml";
  if (fs::exists(yaml, ec)) {
    std::vector<std::string> files = FilesFromMetadata(dir, yaml.string());
    if (!files.empty()) return files;
    LogWarning("mcap", Str() << yaml.string()
                             << " names no existing split file; using the "
                                "*.mcap files of the folder");
  }
  std::vector<std::string> files = McapFilesBySplitNumber(dir);
  if (files.empty()) throw Error("no .mcap files in the bag folder", dir);
  return files;
}

McapMultiReader::McapMultiReader(const std::vector<std::string>& paths,
                                 const McapReaderOptions& options) {
  for (const std::string& p : paths) readers_.push_back(std::make_unique<McapReader>(p, options));
}

McapMultiReader McapMultiReader::Open(const std::string& bag_path,
                                      const McapReaderOptions& options) {
  std::error_code ec;
  if (fs::is_directory(bag_path, ec)) return McapMultiReader(RosBagMcapFiles(bag_path), options);
  return McapMultiReader({bag_path}, options);
}

McapMultiScanSummary McapMultiReader::ForEachMessage(
    const std::function<bool(const McapStreamMessage&)>& fn, const std::set<std::string>& topics) {
  McapMultiScanSummary out;
  McapFilter filter;
  filter.topics = topics;
  for (size_t i = 0; i < readers_.size(); ++i) {
    McapStreamMessage sm;
    sm.file_index = i;
    McapScanSummary s = readers_[i]->ForEachMessage(
        [&](const McapMessageView& v) {
          sm.message = v;
          return fn(sm);
        },
        filter);
    out.messages_delivered += s.messages_delivered;
    out.files.push_back(s);
    if (s.stopped_by_callback) {
      out.stopped_by_callback = true;
      break;
    }
  }
  return out;
}

}  // namespace evortho
