#include "io/output_paths.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "core/error.h"

namespace evortho {
namespace fs = std::filesystem;
namespace {

// Absolute, with symbolic links and ".." resolved as far as the path exists.
fs::path Normal(const std::string& path) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(path), ec);
  return ec ? fs::absolute(path).lexically_normal() : p;
}

// True when `p` equals `folder` or lies below it.
bool IsInside(const fs::path& p, const fs::path& folder) {
  auto a = p.begin(), b = folder.begin();
  for (; b != folder.end(); ++a, ++b) {
    if (b->empty()) continue;  // trailing separator
    if (a == p.end() || *a != *b) return false;
  }
  return true;
}

bool SameFile(const fs::path& a, const fs::path& b) {
  if (a == b) return true;
  std::error_code ec;
  return fs::exists(a, ec) && fs::exists(b, ec) && fs::equivalent(a, b, ec);
}

const char* KindName(fs::file_type t) {
  switch (t) {
    case fs::file_type::directory:
      return "a folder";
    case fs::file_type::block:
      return "a block device";
    case fs::file_type::character:
      return "a character device";
    case fs::file_type::fifo:
      return "a FIFO";
    case fs::file_type::socket:
      return "a socket";
    default:
      return "not a regular file";
  }
}

bool StartsWithAny(const std::string& path, const std::vector<std::string>& magics) {
  std::ifstream f(path, std::ios::binary);
  std::string head(16, '\0');
  f.read(&head[0], 16);
  head.resize(static_cast<size_t>(f.gcount()));
  for (const std::string& m : magics)
    if (head.compare(0, m.size(), m) == 0) return true;
  return false;
}

void CheckAgainstInputs(const fs::path& out, const std::string& path, const std::string& option,
                        const OutputPathOptions& o) {
  for (const std::string& in : o.input_files) {
    if (in.empty()) continue;
    if (SameFile(out, Normal(in)))
      throw Error("the output would replace an input file (" + in + ")", path, option);
  }
  for (const std::string& in : o.input_folders) {
    if (in.empty()) continue;
    const fs::path folder = Normal(in);
    if (out == folder) throw Error("the output names an input folder (" + in + ")", path, option);
    if (IsInside(out, folder) && !o.allow_inside_input_folder)
      throw Error("the output lies inside the input folder " + in +
                      " (it would be read back as input; --force to write it there anyway)",
                  path, option);
  }
}

}  // namespace

std::vector<std::string> TiffMagics() {
  return {std::string("II*\0", 4), std::string("MM\0*", 4), std::string("II+\0", 4),
          std::string("MM\0+", 4)};
}

void CheckOutputFile(const std::string& path, const std::string& option,
                     const OutputPathOptions& o) {
  if (path.empty()) throw Error("empty output path", path, option);
  const fs::path out = Normal(path);
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec);
  if (fs::exists(st) && !fs::is_regular_file(st))
    throw Error(std::string("the output path exists and is ") + KindName(st.type()) +
                    ", not a file: refusing to replace it",
                path, option);
  CheckAgainstInputs(out, path, option, o);
  const fs::path parent = out.parent_path();
  if (!fs::is_directory(parent, ec))
    throw Error("output folder does not exist", parent.string(), option);
  if (::access(parent.c_str(), W_OK) != 0)
    throw Error("output folder is not writable", parent.string(), option);
  if (fs::exists(st) && !o.overwrite && !o.replaceable_magics.empty() &&
      fs::file_size(out, ec) > 0 && !StartsWithAny(out.string(), o.replaceable_magics))
    throw Error(
        "the output path holds a file that is not an earlier output of this kind; "
        "--overwrite to replace it",
        path, option);
}

void CheckOutputFolder(const std::string& path, const std::string& option,
                       const OutputPathOptions& o,
                       const std::vector<std::string>& written_subfolders) {
  if (path.empty()) throw Error("empty output path", path, option);
  const fs::path out = Normal(path);
  std::error_code ec;
  const fs::file_status st = fs::status(out, ec);
  if (fs::exists(st) && !fs::is_directory(st))
    throw Error(std::string("the output folder path exists and is ") +
                    (fs::is_regular_file(st) ? "a file" : KindName(st.type())),
                path, option);
  CheckAgainstInputs(out, path, option, o);
  for (const std::string& sub : written_subfolders) {
    const fs::path written = out / sub;
    for (const std::string& in : o.input_files)
      if (!in.empty() && IsInside(Normal(in), written))
        throw Error("the output would write " + written.string() + ", which holds the input " + in,
                    path, option);
    for (const std::string& in : o.input_folders)
      if (!in.empty() && IsInside(Normal(in), written))
        throw Error("the output would write " + written.string() + ", which holds the input " + in,
                    path, option);
  }
}

}  // namespace evortho
