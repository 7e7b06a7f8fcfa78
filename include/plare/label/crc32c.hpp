// SPDX-License-Identifier: MIT
/// @file label/crc32c.hpp
/// @brief CRC-32C (Castagnoli), the checksum of every label-store record.
///
/// CRC-32C rather than CRC-32 (zlib) because it detects more error patterns at record sizes
/// (Koopman) and is what ext4, iSCSI and LevelDB's log use; written out here (slicing by 8, tables
/// built at compile time) so the store needs no zlib and no SSE4.2 flag. About 1-2 GB/s, far
/// beyond what a fsync-bound log needs.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {

inline constexpr std::uint32_t crc32c_poly = 0x82F63B78u;  // reflected Castagnoli polynomial

constexpr std::array<std::array<std::uint32_t, 256>, 8> make_crc32c_tables() noexcept {
  std::array<std::array<std::uint32_t, 256>, 8> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (c >> 1) ^ crc32c_poly : c >> 1;
    t[0][i] = c;
  }
  for (std::size_t s = 1; s < 8; ++s)
    for (std::size_t i = 0; i < 256; ++i) t[s][i] = (t[s - 1][i] >> 8) ^ t[0][t[s - 1][i] & 0xFFu];
  return t;
}

inline constexpr auto crc32c_tables = make_crc32c_tables();

/// Continues a CRC-32C: `crc32c_update(crc32c_update(0, a), b) == crc32c(a + b)`.
inline std::uint32_t crc32c_update(std::uint32_t crc, const void* data, std::size_t n) noexcept {
  const auto* p = static_cast<const unsigned char*>(data);
  const auto& t = crc32c_tables;
  std::uint32_t c = ~crc;
  while (n >= 8) {
    // byte-wise loads: no alignment or endianness assumptions
    const std::uint32_t lo = c ^ (std::uint32_t(p[0]) | std::uint32_t(p[1]) << 8 |
                                  std::uint32_t(p[2]) << 16 | std::uint32_t(p[3]) << 24);
    c = t[7][lo & 0xFF] ^ t[6][(lo >> 8) & 0xFF] ^ t[5][(lo >> 16) & 0xFF] ^ t[4][lo >> 24] ^
        t[3][p[4]] ^ t[2][p[5]] ^ t[1][p[6]] ^ t[0][p[7]];
    p += 8;
    n -= 8;
  }
  while (n--) c = (c >> 8) ^ t[0][(c ^ *p++) & 0xFFu];
  return ~c;
}

inline std::uint32_t crc32c(const void* data, std::size_t n) noexcept {
  return crc32c_update(0, data, n);
}
inline std::uint32_t crc32c(std::string_view s) noexcept { return crc32c(s.data(), s.size()); }

}  // namespace detail

PLARE_END_NAMESPACE
