// SPDX-License-Identifier: MIT
/// @file core/error.hpp
/// @brief plare's error model. Every message names what was wrong: the option, or the file, the
/// field and the value. Three kinds, one base:
///
/// | type             | what went wrong                              | `plare` exit code |
/// |------------------|----------------------------------------------|-------------------|
/// | `usage_error`    | an option or argument the caller chose       | 2                 |
/// | `data_error`     | a file or one of its fields (path included)  | 1                 |
/// | `internal_error` | a broken invariant inside plare (a bug)      | 3                 |
///
/// A failed operation that is none of these (a network error, a full disk) is a plain
/// `plare::error` and exits 1. Messages start with "plare: " once: code that adds context to a
/// caught error throws a new one built from the caught one's `reason()` (the text without
/// "plare: " and without the option or file part), never from `what()`.
/// `config_error` and `format_error` are the names of release 0.1, kept as aliases.
#pragma once

#include <stdexcept>
#include <type_traits>
#include <string>
#include <string_view>
#include <utility>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

/// The kind of an error: decides the program's exit code.
enum class error_kind { failure, usage, data, internal };

/// Base of every exception plare throws. `what()` is the full message ("plare: ...");
/// `message()` is the text after the prefix, for adding context without doubling it.
class error : public std::runtime_error {
 public:
  explicit error(const std::string& message, error_kind kind = error_kind::failure)
      : std::runtime_error(prefixed(message)), kind_(kind) {}
  error_kind kind() const noexcept { return kind_; }
  /// The message without the leading "plare: ".
  std::string_view message() const noexcept {
    std::string_view w = what();
    return w.substr(w.rfind("plare: ", 0) == 0 ? 7 : 0);
  }

 protected:
  static std::string prefixed(const std::string& m) {
    return m.rfind("plare: ", 0) == 0 ? m : "plare: " + m;
  }

 private:
  error_kind kind_;
};

/// An option or argument is out of range or inconsistent; `option()` names it.
class usage_error : public error {
 public:
  usage_error(std::string option, const std::string& what)
      : error("invalid " + option + ": " + what, error_kind::usage),
        option_(std::move(option)),
        reason_(what) {}
  const std::string& option() const noexcept { return option_; }
  /// What is wrong with the option, without "plare: invalid <option>: ".
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string option_;
  std::string reason_;
};

/// A file on disk is missing, truncated, corrupt or inconsistent; `file()` and `field()` name
/// where (the field may be empty).
class data_error : public error {
 public:
  data_error(std::string file, std::string field, const std::string& what)
      : error(file + (field.empty() ? std::string() : ": field '" + field + "'") + ": " + what,
              error_kind::data),
        file_(std::move(file)),
        field_(std::move(field)),
        reason_(what) {}
  const std::string& file() const noexcept { return file_; }
  const std::string& field() const noexcept { return field_; }
  /// What is wrong, without "plare: <file>: field '<field>': ".
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string file_;
  std::string field_;
  std::string reason_;
};

/// A broken invariant inside plare: a bug to report, never the user's input.
class internal_error : public error {
 public:
  explicit internal_error(const std::string& what)
      : error("internal error: " + what, error_kind::internal) {}
};

/// Release 0.1 names, kept for one release.
using config_error = usage_error;
using format_error = data_error;

/// The `plare` program's exit code for an error of this kind.
constexpr int exit_code(error_kind k) noexcept {
  switch (k) {
    case error_kind::usage:
      return 2;
    case error_kind::internal:
      return 3;
    default:
      return 1;
  }
}

namespace detail {
/// Throws usage_error unless `ok`: cheap precondition checks on user-facing options.
inline void require(bool ok, const char* option, const std::string& what) {
  if (!ok) throw usage_error(option, what);
}
/// Lazy form for hot paths: `make_what` (a callable returning the message) runs only on failure.
template <class F>
requires std::is_invocable_r_v<std::string, F>
inline void require(bool ok, const char* option, F&& make_what) {
  if (!ok) [[unlikely]]
    throw usage_error(option, std::forward<F>(make_what)());
}
}  // namespace detail

PLARE_END_NAMESPACE
