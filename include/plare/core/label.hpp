// SPDX-License-Identifier: MIT
/// @file core/label.hpp
/// @brief Preference labels and teacher results.
///
/// CPL's convention (algorithm.md A.3): y = 1 means the *second* segment is preferred, y = 0 the
/// first, y = 0.5 equal. A VLM's "unsure / no difference" answer is `equal`. A teacher that fails
/// (an API error, an unparseable answer) returns a failed `teacher_result`: that is not a label
/// and never enters training, but it is kept so that nothing already paid for is lost.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "plare/config.hpp"
#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE

/// Which segment of a pair a teacher prefers.
enum class preference : std::int8_t { first = 0, second = 1, equal = -1 };

/// A preference label (the value type the `LabelFilter` and losses read).
struct label {
  preference value = preference::equal;

  /// CPL's target: 0 (first preferred), 1 (second preferred) or 0.5 (equal).
  constexpr double y() const noexcept {
    switch (value) {
      case preference::first:
        return 0.0;
      case preference::second:
        return 1.0;
      case preference::equal:
        break;
    }
    return 0.5;
  }
  constexpr bool is_equal() const noexcept { return value == preference::equal; }
  /// The on-disk code, PLARE's `vlm_label` convention: 0, 1, -1.
  constexpr std::int8_t code() const noexcept { return static_cast<std::int8_t>(value); }

  static constexpr label first() noexcept { return {preference::first}; }
  static constexpr label second() noexcept { return {preference::second}; }
  static constexpr label equal() noexcept { return {preference::equal}; }

  /// From the on-disk code; any other value is a format error naming `where`.
  static label from_code(int code, const std::string& where) {
    if (code == 0) return first();
    if (code == 1) return second();
    if (code == -1) return equal();
    throw data_error(where, "label", "value " + std::to_string(code) + " is not 0, 1 or -1");
  }

  friend constexpr bool operator==(label, label) = default;
};

constexpr std::string_view to_string(preference p) noexcept {
  switch (p) {
    case preference::first:
      return "first";
    case preference::second:
      return "second";
    case preference::equal:
      break;
  }
  return "equal";
}

/// The outcome of asking a teacher about one pair: a label, or a failure with its reason.
/// Both keep the raw answer text (a VLM's analysis and reply) and the costs when known.
struct teacher_result {
  std::optional<label> value;       ///< empty: the teacher failed; see `error`
  std::string raw;                  ///< raw answer text (analysis, reply), kept for audit
  std::string error;                ///< why it failed (empty on success)
  double latency_seconds = 0;       ///< wall time of the call, when measured
  std::int64_t input_tokens = -1;   ///< -1: unknown
  std::int64_t output_tokens = -1;  ///< -1: unknown

  bool ok() const noexcept { return value.has_value(); }

  static teacher_result success(label l, std::string raw_text = {}) {
    teacher_result r;
    r.value = l;
    r.raw = std::move(raw_text);
    return r;
  }
  static teacher_result failure(std::string why, std::string raw_text = {}) {
    teacher_result r;
    r.error = std::move(why);
    r.raw = std::move(raw_text);
    return r;
  }
};

PLARE_END_NAMESPACE
