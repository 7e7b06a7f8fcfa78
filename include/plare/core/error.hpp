// SPDX-License-Identifier: MIT
/// @file core/error.hpp
/// @brief Exception types. Every message names what was wrong: the file, the field, the value.
#pragma once

#include <stdexcept>
#include <string>
#include <utility>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

/// Base of every exception plare throws.
class error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A configuration value is out of range or inconsistent; `option()` names it.
class config_error : public error {
 public:
  config_error(std::string option, const std::string& what)
      : error("plare: invalid " + option + ": " + what), option_(std::move(option)) {}
  const std::string& option() const noexcept { return option_; }

 private:
  std::string option_;
};

/// A file on disk is missing, truncated or inconsistent; `file()` and `field()` name where.
class format_error : public error {
 public:
  format_error(std::string file, std::string field, const std::string& what)
      : error("plare: " + file + (field.empty() ? std::string() : ": field '" + field + "'") + ": " +
              what),
        file_(std::move(file)),
        field_(std::move(field)) {}
  const std::string& file() const noexcept { return file_; }
  const std::string& field() const noexcept { return field_; }

 private:
  std::string file_;
  std::string field_;
};

namespace detail {
/// Throws config_error unless `ok`: used for cheap precondition checks on user-facing options.
inline void require(bool ok, const char* option, const std::string& what) {
  if (!ok) throw config_error(option, what);
}
}  // namespace detail

PLARE_END_NAMESPACE
