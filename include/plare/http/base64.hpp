// SPDX-License-Identifier: MIT
/// @file http/base64.hpp
/// @brief Base64 (RFC 4648) encoding, and decoding of both alphabets with or without padding, as
///        proto3 JSON `bytes` fields accept them (vlm-api.md 1.2).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE
namespace detail {}  // namespace detail
namespace http {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Standard alphabet, padded.
inline std::string base64_encode(const void* data, std::size_t n) {
  static constexpr char abc[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* p = static_cast<const std::uint8_t*>(data);
  std::string out;
  out.reserve((n + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 3 <= n; i += 3) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (std::uint32_t{p[i + 1]} << 8) | p[i + 2];
    out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += abc[(v >> 6) & 63],
        out += abc[v & 63];
  }
  if (i + 1 == n) {
    const std::uint32_t v = std::uint32_t{p[i]} << 16;
    out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += "==";
  } else if (i + 2 == n) {
    const std::uint32_t v = (std::uint32_t{p[i]} << 16) | (std::uint32_t{p[i + 1]} << 8);
    out += abc[(v >> 18) & 63], out += abc[(v >> 12) & 63], out += abc[(v >> 6) & 63], out += '=';
  }
  return out;
}
inline std::string base64_encode(std::string_view s) { return base64_encode(s.data(), s.size()); }
inline std::string base64_encode(const std::vector<std::uint8_t>& v) {
  return base64_encode(v.data(), v.size());
}

/// Decodes standard or URL-safe base64, padded or not; nullopt for anything else (a character
/// outside the alphabet, a misplaced '=', an impossible length).
inline std::optional<std::vector<std::uint8_t>> base64_decode(std::string_view s) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+' || c == '-') return 62;
    if (c == '/' || c == '_') return 63;
    return -1;
  };
  std::size_t n = s.size();
  if (n % 4 == 0 && n >= 1 && s[n - 1] == '=') --n;
  if (n % 4 == 3 && n >= 1 && s.size() % 4 == 0 && s[n - 1] == '=') --n;
  if (n % 4 == 1) return std::nullopt;
  std::vector<std::uint8_t> out;
  out.reserve(n / 4 * 3 + 2);
  std::uint32_t acc = 0;
  int bits = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int v = val(s[i]);
    if (v < 0) return std::nullopt;
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<std::uint8_t>((acc >> bits) & 0xFF));
    }
  }
  return out;
}

}  // namespace http
PLARE_END_NAMESPACE
