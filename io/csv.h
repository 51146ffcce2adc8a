// Small CSV reader for the input contract (header row, comma separated,
// '#' comment lines and blank lines skipped). Errors name file, line, column.
#pragma once

#include <string>
#include <vector>

namespace evortho {

class CsvTable {
 public:
  // Reads `path`; throws evortho::Error if missing, empty or ragged.
  static CsvTable Read(const std::string& path);
  // Parses already-loaded text (`path` is used in messages only).
  static CsvTable Parse(const std::string& text, const std::string& path);

  const std::string& path() const { return path_; }
  const std::vector<std::string>& header() const { return header_; }
  size_t NumRows() const { return rows_.size(); }

  bool HasColumn(const std::string& name) const;
  // Index of a column; throws evortho::Error naming the file and column.
  int Column(const std::string& name) const;

  const std::string& GetString(size_t row, int col) const;
  // Parses a finite number; throws "file: line N, column 'c': ..." otherwise.
  double GetDouble(size_t row, int col) const;
  // Like GetDouble but an empty cell returns `fallback` (NaN allowed).
  double GetDoubleOr(size_t row, int col, double fallback) const;
  int LineNumber(size_t row) const { return line_numbers_[row]; }
  // "line N, column 'c'" for messages.
  std::string Where(size_t row, int col) const;

 private:
  std::string path_;
  std::vector<std::string> header_;
  std::vector<std::vector<std::string>> rows_;
  std::vector<int> line_numbers_;
};

// Writes CSV rows atomically (temporary file + rename).
void WriteCsvAtomic(const std::string& path, const std::vector<std::string>& header,
                    const std::vector<std::vector<std::string>>& rows);

// Formats a double with enough digits for a lossless round trip.
std::string FormatDouble(double v, int precision = 17);

}  // namespace evortho
