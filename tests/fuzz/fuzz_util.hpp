// SPDX-License-Identifier: MIT
/// @file tests/fuzz/fuzz_util.hpp
/// @brief What every libFuzzer target of plare shares: a scratch folder per process (the
///        parsers read files, so each input is written to one first), the packed-folder format
///        that multi-file artifacts (manifest + arrays) are fuzzed as, and the rule that decides
///        what is a finding.
///
/// The rule: a parser given any bytes either returns or throws a `plare::error` (bad input is
/// reported, never a crash); a `data_error` must name its file. Anything else (another
/// exception type, a sanitizer report, a hang past -timeout, memory past -rss_limit_mb) is a
/// finding, and `expect_clean_failure` turns a foreign exception into an abort libFuzzer sees.
#pragma once

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>
#include <typeinfo>
#include <vector>

#include "plare/core/error.hpp"

namespace plare_fuzz {

/// The process's scratch folder (under $TMPDIR, /tmp by default), removed at exit.
inline const std::filesystem::path& scratch() {
  static const std::filesystem::path dir = [] {
    const char* t = std::getenv("TMPDIR");
    auto d =
        std::filesystem::path(t && *t ? t : "/tmp") / ("plare-fuzz-" + std::to_string(::getpid()));
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(scratch(), ec);
    });
    return d;
  }();
  return dir;
}

inline void write_file(const std::filesystem::path& p, std::string_view bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// The packed-folder format: a sequence of files, each "@@FILE <name>\n" then its bytes up to
/// the next "\n@@FILE " (or the end). Any byte string unpacks to something, so mutations stay
/// meaningful; names other than [A-Za-z0-9._-]{1,64} (and "." / "..") are skipped.
inline constexpr std::string_view file_marker = "@@FILE ";

inline bool safe_name(std::string_view n) {
  if (n.empty() || n.size() > 64 || n == "." || n == "..") return false;
  for (char c : n)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '_' || c == '-'))
      return false;
  return true;
}

/// Empties `dir` and writes the files packed in `data` into it.
inline void unpack_folder(const std::filesystem::path& dir, std::string_view data) {
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  std::filesystem::create_directories(dir);
  std::size_t pos = data.find(file_marker);
  while (pos != std::string_view::npos) {
    const std::size_t name_at = pos + file_marker.size();
    const std::size_t nl = data.find('\n', name_at);
    if (nl == std::string_view::npos) return;
    const std::string_view name = data.substr(name_at, nl - name_at);
    const std::size_t next = data.find(std::string("\n") + std::string(file_marker), nl + 1);
    const std::string_view body = data.substr(
        nl + 1, next == std::string_view::npos ? std::string_view::npos : next - nl - 1);
    if (safe_name(name)) write_file(dir / std::string(name), body);
    pos = next == std::string_view::npos ? next : next + 1;
  }
}

/// Packs the regular files of `dir` (the seed-corpus writer's side of `unpack_folder`).
inline std::string pack_folder(const std::filesystem::path& dir) {
  std::string out;
  std::vector<std::filesystem::path> files;
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.is_regular_file()) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    std::ifstream in(f, std::ios::binary);
    std::string body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!out.empty()) out += '\n';
    out += std::string(file_marker) + f.filename().string() + "\n" + body;
  }
  return out;
}

[[noreturn]] inline void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "plare fuzz finding: %s: %s\n", what, detail.c_str());
  std::abort();
}

/// Runs `f`; a plare::error is the expected answer to bad bytes, anything else is a finding.
/// PLARE_FUZZ_VERBOSE=1 prints each refusal: to see how deep a seed gets (a seed the parser
/// refuses early covers little).
template <class F>
void expect_clean_failure(F&& f) {
  static const bool verbose = std::getenv("PLARE_FUZZ_VERBOSE") != nullptr;
  try {
    f();
    if (verbose) std::fprintf(stderr, "plare fuzz: accepted\n");
  } catch (const plare::data_error& e) {
    if (e.file().empty()) finding("data_error without a file", e.what());
    if (verbose) std::fprintf(stderr, "plare fuzz: refused: %s\n", e.what());
  } catch (const plare::internal_error& e) {
    finding("internal_error (a broken invariant) from input bytes", e.what());
  } catch (const plare::error& e) {
    // usage_error / error: reported, not crashed
    if (verbose) std::fprintf(stderr, "plare fuzz: refused: %s\n", e.what());
  } catch (const std::exception& e) {
    finding((std::string("foreign exception ") + typeid(e).name()).c_str(), e.what());
  }
}

}  // namespace plare_fuzz
