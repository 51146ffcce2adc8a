#include "io/stage_cache.h"

#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "core/logging.h"
#include "io/image_io.h"

namespace evortho {
namespace {

constexpr uint32_t kVersion = 1;
// magic[8], version u32, key u64, payload length u64, payload checksum u64.
constexpr size_t kHeaderBytes = 8 + 4 + 8 + 8 + 8;

}  // namespace

std::string CacheReadOutcomeName(CacheReadOutcome outcome) {
  switch (outcome) {
    case CacheReadOutcome::kMissing:
      return "missing";
    case CacheReadOutcome::kStale:
      return "stale";
    case CacheReadOutcome::kCorrupt:
      return "corrupt";
    case CacheReadOutcome::kOk:
      return "ok";
  }
  return "?";
}

void WriteStageCache(const std::string& path, const char* magic, uint64_t key,
                     const std::string& payload) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  CacheWriter header;
  header.Put(*reinterpret_cast<const std::array<char, 8>*>(magic));
  header.Put(kVersion);
  header.Put(key);
  header.Put<uint64_t>(payload.size());
  header.Put(SeedFromBytes(payload.data(), payload.size()));
  const std::string tmp = TemporaryPathFor(path);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(header.bytes().data(), static_cast<std::streamsize>(header.bytes().size()));
    out.write(payload.data(), static_cast<std::streamsize>(payload.size()));
    out.flush();
    if (!out) {
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error("cannot write stage cache", path);
    }
  }
  CommitTemporary(tmp, path);
}

CacheReadOutcome ReadStageCache(const std::string& path, const char* magic, uint64_t key,
                                std::string* payload, std::string* why) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) return CacheReadOutcome::kMissing;
  auto corrupt = [&](const std::string& reason) {
    if (why) *why = reason;
    return CacheReadOutcome::kCorrupt;
  };
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (!in.eof() && in.fail()) return corrupt("unreadable");
  if (bytes.size() < kHeaderBytes) return corrupt("truncated header");
  CacheReader r(bytes);
  const auto stored_magic = r.Get<std::array<char, 8>>();
  if (std::memcmp(stored_magic.data(), magic, 8) != 0) return corrupt("not a cache of this kind");
  const uint32_t version = r.Get<uint32_t>();
  const uint64_t stored_key = r.Get<uint64_t>();
  const uint64_t length = r.Get<uint64_t>();
  const uint64_t checksum = r.Get<uint64_t>();
  if (version != kVersion || stored_key != key) {
    if (why) *why = version != kVersion ? "another format version" : "other inputs or options";
    return CacheReadOutcome::kStale;
  }
  if (length != bytes.size() - kHeaderBytes)
    return corrupt(Str() << "length " << bytes.size() - kHeaderBytes << " bytes, header says "
                         << length);
  if (SeedFromBytes(bytes.data() + kHeaderBytes, length) != checksum)
    return corrupt("checksum mismatch");
  payload->assign(bytes, kHeaderBytes, std::string::npos);
  return CacheReadOutcome::kOk;
}

}  // namespace evortho
