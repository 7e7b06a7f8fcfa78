// SPDX-License-Identifier: MIT
// CSV logs beside the JSONL ones (`log.csv`, `evaluations.csv`; issue 20): appended a line at a
// time and fsynced (io::append_log_line), cut back on resume (io::truncate_log), and verified
// when read. The header names the columns and a last one, `crc32c`: every data line ends with
// the CRC-32C of its text before its last comma (in hex), so a line a crash tore or a byte that
// rotted is found, not read as data; pandas and gnuplot read the file as it is (the check column
// is one more column).
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <plare/core/error.hpp>
#include <plare/io/durable.hpp>
#include <plare/label/crc32c.hpp>
#include <string>
#include <vector>

namespace plare_cli {

/// `fields` joined by commas, then the check column.
inline std::string csv_line(const std::vector<std::string>& fields) {
  std::string s;
  for (const auto& f : fields) s += (s.empty() ? "" : ",") + f;
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", plare::detail::crc32c(s.data(), s.size()));
  return s + "," + crc;
}

/// A number as CSV writes it: 9 significant digits (a float's round trip; the losses and rates
/// are computed in float).
inline std::string csv_number(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.9g", v);
  return b;
}

/// The header line: the columns, then the check column's name (the header is checked whole).
inline std::string csv_header(const std::vector<std::string>& columns) {
  std::string s;
  for (const auto& f : columns) s += (s.empty() ? "" : ",") + f;
  return s + ",crc32c";
}

/// The verified rows of a CSV log: the header (without the check column) and the numbers.
struct csv_table {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
};

namespace detail {
inline std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::size_t pos = 0;
  while (true) {
    const auto c = line.find(',', pos);
    out.push_back(line.substr(pos, c == std::string::npos ? std::string::npos : c - pos));
    if (c == std::string::npos) break;
    pos = c + 1;
  }
  return out;
}
/// The line's text without its check column if the check holds, else empty.
inline bool csv_check(const std::string& line, std::string& body) {
  const auto c = line.rfind(',');
  if (c == std::string::npos) return false;
  body = line.substr(0, c);
  char crc[16];
  std::snprintf(crc, sizeof crc, "%08x", plare::detail::crc32c(body.data(), body.size()));
  return line.substr(c + 1) == crc;
}
}  // namespace detail

/// Reads and verifies `file`: the header must be `columns` + crc32c, every line whole, its check
/// right and its fields numbers. A data_error naming the file, the column and the line otherwise.
inline csv_table read_csv_log(const std::filesystem::path& file,
                              const std::vector<std::string>& columns) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw plare::data_error(file.string(), "", "cannot be read (missing?)");
  csv_table t;
  std::string line;
  std::size_t line_no = 0;
  auto fail = [&](const std::string& column, const std::string& what) {
    throw plare::data_error(file.string(), column, "line " + std::to_string(line_no) + ": " + what);
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (in.eof()) fail("", "is not terminated by a newline (a torn write?)");
    if (line_no == 1) {
      if (line != csv_header(columns))
        fail("", "the header is '" + line + "', not '" + csv_header(columns) + "'");
      t.columns = columns;
      continue;
    }
    std::string body;
    if (!detail::csv_check(line, body)) fail("crc32c", "checksum mismatch (a corrupt line)");
    auto f = detail::split_csv(body);
    if (f.size() != columns.size())
      fail("",
           std::to_string(f.size()) + " fields, the header has " + std::to_string(columns.size()));
    std::vector<double> row;
    for (std::size_t k = 0; k < f.size(); ++k) {
      char* end = nullptr;
      const double v = std::strtod(f[k].c_str(), &end);
      if (f[k].empty() || end != f[k].c_str() + f[k].size())
        fail(columns[k], "'" + f[k] + "' is not a number");
      row.push_back(v);
    }
    t.rows.push_back(std::move(row));
  }
  if (line_no == 0) fail("", "is empty (no header)");
  return t;
}

/// Opens a CSV log for appending on (re)start: keeps the header and the whole, checked lines
/// whose first column (the step) is at most `step`, cuts the file back after them (a resumed run
/// recomputes the rest; an appended log is never rewritten from the start), and writes the header
/// if nothing is kept. Returns the kept rows.
inline std::vector<std::vector<double>> keep_csv_until(const std::filesystem::path& file,
                                                       const std::vector<std::string>& columns,
                                                       double step) {
  std::vector<std::vector<double>> kept;
  std::uint64_t keep = 0;
  if (step > 0 && std::filesystem::exists(file)) {
    std::ifstream in(file, std::ios::binary);
    std::uint64_t offset = 0;
    std::size_t line_no = 0;
    for (std::string line; std::getline(in, line);) {
      const bool whole = !in.eof();
      if (!whole) break;
      ++line_no;
      std::string body;
      if (line_no == 1) {
        if (line != csv_header(columns)) break;
      } else {
        if (!detail::csv_check(line, body)) break;
        const auto f = detail::split_csv(body);
        if (f.size() != columns.size()) break;
        std::vector<double> row;
        for (const auto& x : f) row.push_back(std::strtod(x.c_str(), nullptr));
        if (row.front() > step) break;
        kept.push_back(std::move(row));
      }
      offset += line.size() + 1;
      keep = offset;
    }
  }
  std::filesystem::create_directories(file.parent_path());
  plare::io::truncate_log(file, keep);
  if (keep == 0) {
    kept.clear();
    plare::io::append_log_line(file, csv_header(columns));
  }
  return kept;
}

/// CPL's training-log columns (its `log.csv`): one line per logging window.
inline const std::vector<std::string>& train_csv_columns() {
  static const std::vector<std::string> c = {"step",     "loss", "accuracy", "bc_loss",
                                             "cpl_loss", "lr",   "wall_time"};
  return c;
}
/// The evaluation points of evaluations.jsonl as CSV.
inline const std::vector<std::string>& evaluation_csv_columns() {
  static const std::vector<std::string> c = {"step", "episodes", "success_rate", "mean_return"};
  return c;
}

}  // namespace plare_cli
