#include "tests/fuzz/fuzz_util.h"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

#include "core/logging.h"

namespace evortho::fuzz {
namespace {

class QuietSink : public ProgressSink {
 public:
  void Log(LogLevel, const std::string&, const std::string&) override {}
  void Progress(const std::string&, int64_t, int64_t) override {}
};

void RemoveTempDir() {
  std::error_code ec;
  std::filesystem::remove_all(TempDir(), ec);
}

}  // namespace

void Init() {
  static const bool done = [] {
    SetSink(std::make_shared<QuietSink>());
    return true;
  }();
  (void)done;
}

const std::string& TempDir() {
  // Never destroyed: the atexit handler that removes the folder runs after
  // the destructors of statics constructed before it was registered.
  static const std::string* dir = [] {
    const char* base = std::getenv("TMPDIR");
    auto* d = new std::string(std::string(base && *base ? base : "/tmp") + "/evortho-fuzz-" +
                              std::to_string(::getpid()));
    std::filesystem::create_directories(*d);
    std::atexit(RemoveTempDir);
    return d;
  }();
  return *dir;
}

std::string WriteTemp(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = TempDir() + "/" + name;
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  if (!f) Fail("cannot write " + path);
  return path;
}

std::string WriteTemp(const std::string& name, const std::string& bytes) {
  return WriteTemp(name, reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
}

std::vector<std::string> SplitParts(const uint8_t* data, size_t size, size_t max_parts) {
  const std::string all(reinterpret_cast<const char*>(data), size);
  const std::string sep = "\n====\n";
  std::vector<std::string> parts;
  size_t begin = 0;
  while (parts.size() + 1 < max_parts) {
    const size_t at = all.find(sep, begin);
    if (at == std::string::npos) break;
    parts.push_back(all.substr(begin, at - begin));
    begin = at + sep.size();
  }
  parts.push_back(all.substr(begin));
  return parts;
}

void Fail(const std::string& what) {
  std::fprintf(stderr, "fuzz invariant violated: %s\n", what.c_str());
  std::abort();
}

}  // namespace evortho::fuzz
