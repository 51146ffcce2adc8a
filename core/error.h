// One exception type for user and data errors, carrying file/field context.
// Programmer errors use EVORTHO_CHECK, which throws InternalError: a library
// embedded in another program reports them instead of aborting it.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

namespace evortho {

class Error : public std::runtime_error {
 public:
  // `file` is the input file (or folder) at fault, `field` the column, key,
  // line or dataset within it. Both may be empty.
  explicit Error(const std::string& message, std::string file = "", std::string field = "");

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }

 private:
  std::string message_;
  std::string file_;
  std::string field_;
};

// A broken internal invariant (EVORTHO_CHECK): a bug, not bad input.
class InternalError : public Error {
 public:
  InternalError(const char* file, int line, const char* condition);
};

// Thrown when the user cancelled (Ctrl-C or a callback).
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled by user") {}
};

}  // namespace evortho

#define EVORTHO_CHECK(cond)                                                 \
  do {                                                                      \
    if (!(cond)) throw ::evortho::InternalError(__FILE__, __LINE__, #cond); \
  } while (0)
