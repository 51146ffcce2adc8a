// Shared test helpers: temporary folders, paths to fixtures and the CLI.
#pragma once

#include <string>

namespace evortho::testing {

// A fresh, empty temporary directory, removed at destruction.
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "evortho_test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::string& path() const { return path_; }
  std::string Join(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

std::string SourceDir();    // repository root
std::string TestDataDir();  // tests/data
std::string CliPath();      // the evortho executable (from $EVORTHO_CLI)

// Runs a shell command; returns the exit status, captures stdout+stderr.
int RunCommand(const std::string& command, std::string* output = nullptr);

void WriteTextFile(const std::string& path, const std::string& content);
std::string ReadTextFile(const std::string& path);

}  // namespace evortho::testing
