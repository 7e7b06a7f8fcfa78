// SPDX-License-Identifier: MIT
/// @file io/json_number.hpp
/// @brief JSON numbers read as C++ integers with their range checked.
///
/// nlohmann's `get<long>()` of the JSON number 7.8e39 is a float-to-integer conversion out of
/// range, which is undefined behaviour (UBSan reports it; issue 22's label-store fuzzer found
/// it), and `get<int>()` of 2^40 silently wraps. Every integer plare reads from a file goes
/// through `json_as`: an integer JSON number that the type holds, else an error naming the value.
#pragma once

#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
namespace detail {

/// A JSON value that is not what the reader needs (`what()` names the value); the readers turn
/// it into a data_error naming the file and the field.
struct json_value_error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// `j` as the integer type T when it is an integer JSON number within T's range.
template <class T>
requires std::is_integral_v<T> &&
    (!std::is_same_v<T, bool>)std::optional<T> json_integer(const nlohmann::json& j) {
  if (j.is_number_unsigned()) {
    const auto u = j.get<std::uint64_t>();
    if (u <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())) return static_cast<T>(u);
    return std::nullopt;
  }
  if (j.is_number_integer()) {
    const auto v = j.get<std::int64_t>();
    if constexpr (std::is_signed_v<T>) {
      if (v >= static_cast<std::int64_t>(std::numeric_limits<T>::min()) &&
          v <= static_cast<std::int64_t>(std::numeric_limits<T>::max()))
        return static_cast<T>(v);
    } else {
      if (v >= 0 && static_cast<std::uint64_t>(v) <= std::numeric_limits<T>::max())
        return static_cast<T>(v);
    }
  }
  return std::nullopt;
}

template <class T>
struct is_integer_vector : std::false_type {};
template <class U>
struct is_integer_vector<std::vector<U>>
    : std::bool_constant<std::is_integral_v<U> && !std::is_same_v<U, bool>> {};

/// `j` as T: integers (and vectors of them) range-checked as above, floating point from any JSON
/// number, everything else through nlohmann (whose type errors are exceptions, not UB).
/// @throws json_value_error for an integer that is not one or out of range.
template <class T>
T json_as(const nlohmann::json& j) {
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>) {
    if (const auto v = json_integer<T>(j)) return *v;
    throw json_value_error("is not an integer" + std::string(j.is_number() ? " in range" : "") +
                           " (value " +
                           j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + ")");
  } else if constexpr (is_integer_vector<T>::value) {
    if (!j.is_array())
      throw json_value_error("is not an array (value " +
                             j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
                             ")");
    T out;
    for (const auto& x : j) out.push_back(json_as<typename T::value_type>(x));
    return out;
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!j.is_number())
      throw json_value_error("is not a number (value " +
                             j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
                             ")");
    return j.get<T>();
  } else {
    return j.get<T>();
  }
}

/// `j[key]` as T (`json_as`), `fallback` when `j` has no `key`.
template <class T>
T json_value_or(const nlohmann::json& j, const char* key, T fallback) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  return json_as<T>(j[key]);
}

}  // namespace detail
}  // namespace io
PLARE_END_NAMESPACE
