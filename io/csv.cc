#include "io/csv.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "io/image_io.h"

namespace evortho {
namespace {

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (s[b] == ' ' || s[b] == '\t' || s[b] == '\r')) ++b;
  while (e > b && (s[e - 1] == ' ' || s[e - 1] == '\t' || s[e - 1] == '\r')) --e;
  return s.substr(b, e - b);
}

std::vector<std::string> SplitLine(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  bool quoted = false;
  for (char c : line) {
    if (c == '"') {
      quoted = !quoted;
    } else if (c == ',' && !quoted) {
      out.push_back(Trim(cell));
      cell.clear();
    } else {
      cell += c;
    }
  }
  out.push_back(Trim(cell));
  return out;
}

}  // namespace

CsvTable CsvTable::Read(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot open CSV file (missing or unreadable)", path);
  std::stringstream ss;
  ss << f.rdbuf();
  return Parse(ss.str(), path);
}

CsvTable CsvTable::Parse(const std::string& text, const std::string& path) {
  CsvTable t;
  t.path_ = path;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 && line.size() >= 3 && static_cast<unsigned char>(line[0]) == 0xEF)
      line = line.substr(3);  // UTF-8 BOM
    const std::string trimmed = Trim(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    auto cells = SplitLine(trimmed);
    if (t.header_.empty()) {
      if (cells.size() == 1)
        for (const char sep : {';', '\t'})
          if (cells[0].find(sep) != std::string::npos)
            throw Error(std::string("the header is separated by '") + (sep == ';' ? ";" : "\\t") +
                            "', not ',': write comma-separated values",
                        path, "line " + std::to_string(line_no));
      for (auto& c : cells) {
        if (c.empty())
          throw Error("empty column name in header", path, "line " + std::to_string(line_no));
      }
      t.header_ = std::move(cells);
      continue;
    }
    if (cells.size() != t.header_.size())
      throw Error("expected " + std::to_string(t.header_.size()) + " columns, found " +
                      std::to_string(cells.size()),
                  path, "line " + std::to_string(line_no));
    t.rows_.push_back(std::move(cells));
    t.line_numbers_.push_back(line_no);
  }
  if (t.header_.empty()) throw Error("CSV file is empty (no header)", path);
  return t;
}

bool CsvTable::HasColumn(const std::string& name) const {
  for (const auto& h : header_)
    if (h == name) return true;
  return false;
}

int CsvTable::Column(const std::string& name) const {
  for (size_t i = 0; i < header_.size(); ++i)
    if (header_[i] == name) return static_cast<int>(i);
  std::string have;
  for (const auto& h : header_) have += (have.empty() ? "" : ",") + h;
  throw Error("missing column '" + name + "' (header is: " + have + ")", path_,
              "column '" + name + "'");
}

const std::string& CsvTable::GetString(size_t row, int col) const { return rows_.at(row).at(col); }

std::string CsvTable::Where(size_t row, int col) const {
  return "line " + std::to_string(line_numbers_[row]) + ", column '" + header_[col] + "'";
}

double CsvTable::GetDouble(size_t row, int col) const {
  const std::string& s = GetString(row, col);
  if (s.empty()) throw Error("empty value", path_, Where(row, col));
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str() || *end != '\0' || errno == ERANGE)
    throw Error("not a number: '" + s + "'", path_, Where(row, col));
  if (!std::isfinite(v)) throw Error("value is NaN or infinite", path_, Where(row, col));
  return v;
}

double CsvTable::GetDoubleOr(size_t row, int col, double fallback) const {
  const std::string& s = GetString(row, col);
  if (s.empty() || s == "nan" || s == "NaN") return fallback;
  return GetDouble(row, col);
}

std::string FormatDouble(double v, int precision) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*g", precision, v);
  return buf;
}

void WriteCsvAtomic(const std::string& path, const std::vector<std::string>& header,
                    const std::vector<std::vector<std::string>>& rows) {
  const std::string tmp = TemporaryPathFor(path);
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw Error("cannot write file", path);
    for (size_t i = 0; i < header.size(); ++i) f << (i ? "," : "") << header[i];
    f << "\n";
    for (const auto& r : rows) {
      for (size_t i = 0; i < r.size(); ++i) f << (i ? "," : "") << r[i];
      f << "\n";
    }
    if (!f) throw Error("write failed", path);
  }
  CommitTemporary(tmp, path);
}

}  // namespace evortho
