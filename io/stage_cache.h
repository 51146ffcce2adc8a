// Binary cache files of finished pipeline stages in the work folder, so that
// a rerun after a kill (SIGKILL, power cut) resumes instead of starting over
// (issue 18). A file holds a magic, a format version, the 64-bit key of
// everything that determined its content, the payload length and an FNV-1a
// checksum of the payload; it is written atomically (temporary + rename).
// A file with another key is stale; a short, long or damaged one is corrupt
// and never trusted.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstring>
#include <string>
#include <type_traits>
#include <vector>

#include "core/seed.h"

namespace evortho {

// Hash of the inputs and options of a stage (FNV-1a, chained).
class CacheKeyBuilder {
 public:
  explicit CacheKeyBuilder(uint64_t seed = kFnvOffsetBasis) : hash_(seed) {}
  void AddBytes(const void* data, size_t size) { hash_ = SeedFromBytes(data, size, hash_); }
  template <typename T, typename = std::enable_if_t<std::is_arithmetic_v<T> || std::is_enum_v<T>>>
  void Add(T value) {
    // Widened so that the key does not depend on the declared width.
    if constexpr (std::is_floating_point_v<T>) {
      const double v = value;
      AddBytes(&v, sizeof v);
    } else {
      const int64_t v = static_cast<int64_t>(value);
      AddBytes(&v, sizeof v);
    }
  }
  void Add(const std::string& s) {
    Add(static_cast<uint64_t>(s.size()));
    AddBytes(s.data(), s.size());
  }
  uint64_t value() const { return hash_; }

 private:
  uint64_t hash_;
};

// Appends plain values to a byte string.
class CacheWriter {
 public:
  template <typename T>
  void Put(const T& value) {
    static_assert(std::is_trivially_copyable_v<T>);
    bytes_.append(reinterpret_cast<const char*>(&value), sizeof(T));
  }
  void PutString(const std::string& s) {
    Put<uint64_t>(s.size());
    bytes_.append(s);
  }
  template <typename T>
  void PutVector(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    Put<uint64_t>(v.size());
    bytes_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

// Reads what CacheWriter wrote. Reading past the end, or a count larger
// than what is left, sets ok() false and yields zeros / empty values.
class CacheReader {
 public:
  explicit CacheReader(const std::string& bytes) : bytes_(bytes) {}
  template <typename T>
  T Get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T value{};
    if (!Take(sizeof(T))) return value;
    std::memcpy(&value, bytes_.data() + pos_ - sizeof(T), sizeof(T));
    return value;
  }
  std::string GetString() {
    const uint64_t n = Get<uint64_t>();
    if (!Take(n)) return {};
    return bytes_.substr(pos_ - n, n);
  }
  template <typename T>
  std::vector<T> GetVector() {
    const uint64_t n = Get<uint64_t>();
    if (n > (bytes_.size() - pos_) / sizeof(T) || !Take(n * sizeof(T))) {
      ok_ = false;
      return {};
    }
    std::vector<T> v(n);
    std::memcpy(v.data(), bytes_.data() + pos_ - n * sizeof(T), n * sizeof(T));
    return v;
  }
  // A count of elements that must each take at least `min_bytes` (guards
  // loops over counts read from the file).
  uint64_t GetCount(size_t min_bytes) {
    const uint64_t n = Get<uint64_t>();
    if (n > (bytes_.size() - pos_) / std::max<size_t>(1, min_bytes)) {
      ok_ = false;
      return 0;
    }
    return n;
  }
  bool ok() const { return ok_; }
  bool AtEnd() const { return pos_ == bytes_.size(); }

 private:
  bool Take(uint64_t n) {
    if (!ok_ || n > bytes_.size() - pos_) {
      ok_ = false;
      return false;
    }
    pos_ += n;
    return true;
  }
  const std::string& bytes_;
  size_t pos_ = 0;
  bool ok_ = true;
};

enum class CacheReadOutcome {
  kMissing,  // no file
  kStale,    // written for other inputs or options (another key, version)
  kCorrupt,  // truncated, too long, bad magic or checksum
  kOk,
};
std::string CacheReadOutcomeName(CacheReadOutcome outcome);

// Writes `payload` under `key` to `path` atomically (throws evortho::Error).
// `magic` is 8 characters naming the kind of cache.
void WriteStageCache(const std::string& path, const char* magic, uint64_t key,
                     const std::string& payload);

// Reads the payload when the file exists, is intact and carries `key`;
// `why` (optional) gets a short reason for anything but kOk/kMissing.
CacheReadOutcome ReadStageCache(const std::string& path, const char* magic, uint64_t key,
                                std::string* payload, std::string* why = nullptr);

}  // namespace evortho
