// SPDX-License-Identifier: MIT
/// @file io/manifest.hpp
/// @brief JSON manifests: every on-disk object of plare is a directory of `.npy` arrays plus a
///        `manifest.json` naming its format, format version, sizes and settings.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/*.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "plare/core/error.hpp"
#include "plare/io/json_number.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

using json = nlohmann::json;

/// Writes `j` as `dir/manifest.json` atomically (temporary file, then rename).
inline void write_manifest(const std::filesystem::path& dir, const json& j) {
  std::filesystem::create_directories(dir);
  const auto file = dir / "manifest.json";
  auto tmp = file;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw error(file.string() + ": cannot open for writing");
    out << j.dump(2) << '\n';
    out.flush();
    if (!out) throw error(file.string() + ": write failed (disk full?)");
  }
  std::filesystem::rename(tmp, file);
}

/// Reads `dir/manifest.json` and checks its `format` and `format_version` (1..max_version).
inline json read_manifest(const std::filesystem::path& dir, const std::string& format,
                          int max_version) {
  const auto file = dir / "manifest.json";
  const std::string name = file.string();
  if (!std::filesystem::exists(dir)) throw data_error(dir.string(), "", "directory does not exist");
  if (!std::filesystem::exists(file)) throw data_error(name, "", "file is missing");
  std::ifstream in(file);
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw data_error(name, "", std::string("not valid JSON: ") + e.what());
  }
  if (!j.is_object()) throw data_error(name, "", "not a JSON object");
  if (!j.contains("format") || !j["format"].is_string())
    throw data_error(name, "format", "missing (expected \"" + format + "\")");
  if (j["format"] != format)
    throw data_error(name, "format",
                     "is \"" + j["format"].get<std::string>() + "\", expected \"" + format + "\"");
  if (!j.contains("format_version") || !j["format_version"].is_number_integer())
    throw data_error(name, "format_version", "missing or not an integer");
  const auto iv = detail::json_integer<int>(j["format_version"]);
  const int v = iv ? *iv : -1;  // 2^32 + 1 is no version 1
  if (v < 1 || v > max_version)
    throw data_error(name, "format_version",
                     "unknown version " + j["format_version"].dump() + " (this plare reads 1.." +
                         std::to_string(max_version) + ")");
  return j;
}

/// `j[field]` as T; a missing field or a wrong type is a format error naming both.
template <class T>
T get_field(const json& j, const std::string& file, const std::string& field) {
  if (!j.is_object() || !j.contains(field)) throw data_error(file, field, "missing");
  try {
    return detail::json_as<T>(j.at(field));  // integers range-checked (issue 22)
  } catch (const detail::json_value_error& e) {
    throw data_error(file, field, e.what());
  } catch (const json::exception&) {
    throw data_error(file, field, "has the wrong type (value " + j.at(field).dump() + ")");
  }
}

/// `j[field]` as T (checked like `get_field`), `fallback` when absent: in place of nlohmann's
/// `value()`, whose wrong-type error names no file and whose integers are not range-checked.
template <class T>
T field_or(const json& j, const std::string& file, const std::string& field, T fallback) {
  if (!j.is_object() || !j.contains(field)) return fallback;
  return get_field<T>(j, file, field);
}

}  // namespace io
PLARE_END_NAMESPACE
