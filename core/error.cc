#include "core/error.h"

namespace evortho {
namespace {
std::string Compose(const std::string& message, const std::string& file, const std::string& field) {
  std::string out;
  if (!file.empty()) out += file;
  if (!field.empty()) out += (out.empty() ? "" : ": ") + field;
  if (!out.empty()) out += ": ";
  return out + message;
}
}  // namespace

Error::Error(const std::string& message, std::string file, std::string field)
    : std::runtime_error(Compose(message, file, field)),
      message_(message),
      file_(std::move(file)),
      field_(std::move(field)) {}

InternalError::InternalError(const char* file, int line, const char* condition)
    : Error(std::string("internal error (a bug; please report it): check failed: ") + condition,
            file, "line " + std::to_string(line)) {}

}  // namespace evortho
