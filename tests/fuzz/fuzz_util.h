// Shared pieces of the libFuzzer targets in tests/fuzz (see CMakeLists.txt).
// Contract of every target: bad input may throw evortho::Error (the named
// error a user sees); any other exception, a crash, a sanitizer report, a
// hang or an unbounded allocation is a bug.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/error.h"

namespace evortho::fuzz {

// Silences logging (warnings on every input would flood the output); once.
void Init();

// A per-process scratch folder (created on first use, removed at exit).
const std::string& TempDir();

// Writes the bytes to TempDir()/name and returns the path.
std::string WriteTemp(const std::string& name, const uint8_t* data, size_t size);
std::string WriteTemp(const std::string& name, const std::string& bytes);

// Splits the input at each "\n====\n" (multi-file inputs).
std::vector<std::string> SplitParts(const uint8_t* data, size_t size, size_t max_parts);

// Runs fn; evortho::Error is an accepted outcome, anything else propagates
// (an uncaught exception aborts: libFuzzer records it as a crash).
template <class F>
void Expect(F&& fn) {
  try {
    fn();
  } catch (const Error&) {
  }
}

// Aborts with a message: an invariant of a parser's result does not hold.
[[noreturn]] void Fail(const std::string& what);

}  // namespace evortho::fuzz
