// SPDX-License-Identifier: MIT
/// @file io/npy.hpp
/// @brief NumPy `.npy` arrays: write (version 1.0, C order, little-endian) and read with errors
///        that name the file, the field and what was wrong (truncation, dtype, shape).
///
/// Our own reader rather than xtensor's `load_npy`: a truncated array or a shape mismatch must
/// say which file and which dataset field, and a float32 file must load into a double dataset.
/// `xtensor/xarray.hpp` (component plare::xtensor) adapts the arrays to `xt::xarray` for users who
/// want them there.
#pragma once

#if !defined(PLARE_HAS_IO)
#error "plare/io/*.hpp needs the plare::io CMake target (it defines PLARE_HAS_IO)"
#endif

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <span>
#include <string>
#include <type_traits>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/io/durable.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// Element types we read and write.
enum class dtype { f4, f8, i1, u1, i4, i8, b1 };

namespace detail {
inline const char* descr(dtype t) {
  switch (t) {
    case dtype::f4:
      return "<f4";
    case dtype::f8:
      return "<f8";
    case dtype::i1:
      return "|i1";
    case dtype::u1:
      return "|u1";
    case dtype::i4:
      return "<i4";
    case dtype::i8:
      return "<i8";
    case dtype::b1:
      return "|b1";
  }
  return "?";
}
inline std::size_t item_size(dtype t) {
  switch (t) {
    case dtype::f4:
    case dtype::i4:
      return 4;
    case dtype::f8:
    case dtype::i8:
      return 8;
    default:
      return 1;
  }
}
template <class T>
constexpr dtype dtype_of() {
  if constexpr (std::is_same_v<T, float>)
    return dtype::f4;
  else if constexpr (std::is_same_v<T, double>)
    return dtype::f8;
  else if constexpr (std::is_same_v<T, std::int8_t>)
    return dtype::i1;
  else if constexpr (std::is_same_v<T, std::uint8_t>)
    return dtype::u1;
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return dtype::i4;
  else if constexpr (std::is_same_v<T, std::int64_t> || std::is_same_v<T, long> ||
                     std::is_same_v<T, long long>)
    return dtype::i8;
  else
    static_assert(sizeof(T) == 0, "plare: npy supports float, double, int8, uint8, int32, int64");
}
inline std::string shape_string(const std::vector<std::int64_t>& s) {
  std::string r = "(";
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (i) r += ", ";
    r += std::to_string(s[i]);
  }
  if (s.size() == 1) r += ",";
  return r + ")";
}
}  // namespace detail

/// What an npy header says.
struct npy_header {
  dtype type = dtype::f8;
  std::vector<std::int64_t> shape;
  std::size_t data_offset = 0;
  std::int64_t element_count() const {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    return n;
  }
};

/// The bytes of an npy header (magic, version 1.0, length, dict padded to 64) for `shape`.
inline std::string npy_header_bytes(dtype t, const std::vector<std::int64_t>& shape,
                                    const std::string& file) {
  std::string header = "{'descr': '" + std::string(detail::descr(t)) +
                       "', 'fortran_order': False, 'shape': " + detail::shape_string(shape) + ", }";
  // magic(6) + version(2) + header length(2) + header + '\n', padded to a multiple of 64
  const std::size_t unpadded = 10 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  if (header.size() > 65535) throw data_error(file, "", "npy header too long");
  const auto len = static_cast<std::uint16_t>(header.size());
  std::string out = {'\x93',
                     'N',
                     'U',
                     'M',
                     'P',
                     'Y',
                     1,
                     0,
                     static_cast<char>(len & 0xff),
                     static_cast<char>(len >> 8)};
  return out + header;
}

/// Checks that `shape` holds `n` elements. @throws format_error naming `file`.
inline void check_npy_shape(std::size_t n, const std::vector<std::int64_t>& shape,
                            const std::string& file) {
  std::int64_t want = 1;
  for (auto d : shape) want *= d;
  if (want != static_cast<std::int64_t>(n))
    throw data_error(file, "",
                     "shape " + detail::shape_string(shape) + " does not hold " +
                         std::to_string(n) + " elements");
}

/// Writes `data` (C order, shape `shape`) to `file` atomically: a temporary file renamed into
/// place, so a crash never leaves a half-written array under the real name. (Artifacts are
/// written through `io::artifact_writer` instead, which also fsyncs and checksums.)
template <class T>
void write_npy(const std::filesystem::path& file, std::span<const T> data,
               const std::vector<std::int64_t>& shape) {
  check_npy_shape(data.size(), shape, file.string());
  const std::string header = npy_header_bytes(detail::dtype_of<T>(), shape, file.string());
  auto tmp = file;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw data_error(file.string(), "", "cannot open for writing");
    out.write(header.data(), static_cast<std::streamsize>(header.size()));
    out.write(reinterpret_cast<const char*>(data.data()),
              static_cast<std::streamsize>(data.size_bytes()));
    out.flush();
    if (!out) throw error(file.string() + ": write failed (disk full?)");
  }
  std::filesystem::rename(tmp, file);
}

/// The longest npy header accepted (numpy's own reader refuses more than 10000 bytes unless told).
inline constexpr std::size_t max_npy_header_bytes = std::size_t{1} << 20;
/// The largest dimension accepted in an npy shape.
inline constexpr std::int64_t max_npy_dimension = std::int64_t{1} << 40;

/// Reads and checks the header of an npy file. `field` names the dataset field for errors.
/// The shape's data size is checked to fit in 2^62 bytes, so `element_count()` cannot overflow.
inline npy_header read_npy_header(std::istream& in, const std::string& file,
                                  const std::string& field) {
  char magic[8];
  if (!in.read(magic, 8) || std::memcmp(magic, "\x93NUMPY", 6) != 0)
    throw data_error(file, field, "not an npy file (bad magic bytes)");
  const int major = static_cast<unsigned char>(magic[6]);
  std::size_t header_len = 0, prefix = 0;
  if (major == 1) {
    unsigned char b[2];
    if (!in.read(reinterpret_cast<char*>(b), 2))
      throw data_error(file, field, "truncated npy header");
    header_len = b[0] | (static_cast<std::size_t>(b[1]) << 8);
    prefix = 10;
  } else if (major == 2 || major == 3) {
    unsigned char b[4];
    if (!in.read(reinterpret_cast<char*>(b), 4))
      throw data_error(file, field, "truncated npy header");
    header_len = b[0] | (static_cast<std::size_t>(b[1]) << 8) |
                 (static_cast<std::size_t>(b[2]) << 16) | (static_cast<std::size_t>(b[3]) << 24);
    prefix = 12;
  } else {
    throw data_error(file, field, "unsupported npy version " + std::to_string(major));
  }
  // numpy writes headers of a few hundred bytes (and by default reads none over 10000): a
  // length field of up to 4 GiB (versions 2 and 3) must not allocate before the bytes are seen
  if (header_len > max_npy_header_bytes)
    throw data_error(file, field,
                     "npy header length " + std::to_string(header_len) + " is implausible (over " +
                         std::to_string(max_npy_header_bytes) + " bytes)");
  std::string h(header_len, '\0');
  if (!in.read(h.data(), static_cast<std::streamsize>(header_len)))
    throw data_error(file, field, "truncated npy header");
  npy_header out;
  out.data_offset = prefix + header_len;
  auto value_of = [&](const std::string& key) -> std::string {
    const auto k = h.find("'" + key + "'");
    if (k == std::string::npos) throw data_error(file, field, "npy header has no '" + key + "'");
    auto c = h.find(':', k);
    if (c == std::string::npos) throw data_error(file, field, "malformed npy header");
    ++c;
    while (c < h.size() && h[c] == ' ') ++c;
    return h.substr(c);
  };
  {
    const std::string v = value_of("descr");
    const auto q = v.find('\'', 1);
    if (v.empty() || v[0] != '\'' || q == std::string::npos)
      throw data_error(file, field, "malformed npy descr");
    const std::string d = v.substr(1, q - 1);
    bool found = false;
    for (dtype t : {dtype::f4, dtype::f8, dtype::i1, dtype::u1, dtype::i4, dtype::i8, dtype::b1}) {
      std::string want = detail::descr(t);
      if (d == want || (want[0] == '|' && d.size() == 3 && d.substr(1) == want.substr(1))) {
        out.type = t;
        found = true;
      }
    }
    if (!found)
      throw data_error(file, field,
                       "unsupported dtype '" + d + "' (plare reads <f4 <f8 <i8 <i4 |i1 |u1 |b1)");
  }
  if (value_of("fortran_order").rfind("False", 0) != 0)
    throw data_error(file, field, "Fortran-ordered arrays are not supported; save with C order");
  {
    const std::string v = value_of("shape");
    if (v.empty() || v[0] != '(') throw data_error(file, field, "malformed npy shape");
    const auto close = v.find(')');
    std::string inner = v.substr(1, close - 1);
    std::size_t pos = 0;
    while (pos < inner.size()) {
      while (pos < inner.size() && (inner[pos] == ' ' || inner[pos] == ',')) ++pos;
      if (pos >= inner.size()) break;
      std::size_t end = pos;
      while (end < inner.size() && inner[end] >= '0' && inner[end] <= '9') ++end;
      if (end == pos) throw data_error(file, field, "malformed npy shape '" + inner + "'");
      // at most 2^40 per dimension (no file is larger), so 13 digits; std::stoll would throw
      // std::out_of_range past 19
      const std::string digits = inner.substr(pos, end - pos);
      const auto d = digits.size() > 13 ? max_npy_dimension + 1 : std::stoll(digits);
      if (d > max_npy_dimension)
        throw data_error(file, field,
                         "implausible dimension " + digits + " in npy shape '" + inner + "'");
      out.shape.push_back(d);
      pos = end;
    }
    // the bytes the shape needs, without overflow: a product over 2^62 is no real file
    std::uint64_t bytes = detail::item_size(out.type);
    for (auto d : out.shape)
      if (__builtin_mul_overflow(bytes, static_cast<std::uint64_t>(d), &bytes) ||
          bytes > (std::uint64_t{1} << 62))
        throw data_error(file, field,
                         "implausible npy shape " + detail::shape_string(out.shape) +
                             ": its data would not fit in 2^62 bytes");
  }
  return out;
}

/// The result of reading an array: its values converted to T, and its shape.
template <class T>
struct npy_array {
  std::vector<T> data;
  std::vector<std::int64_t> shape;
};

namespace detail {
template <class T, class U>
void convert_into(std::vector<T>& out, const char* bytes, std::size_t n) {
  out.resize(n);
  if (n == 0) return;  // an empty array: no bytes to copy (and memcpy from null is undefined)
  if constexpr (std::is_same_v<T, U>) {
    std::memcpy(out.data(), bytes, n * sizeof(T));
  } else {
    for (std::size_t i = 0; i < n; ++i) {
      U u;
      std::memcpy(&u, bytes + i * sizeof(U), sizeof(U));
      out[i] = static_cast<T>(u);
    }
  }
}
}  // namespace detail

/// Reads `file` as an array of T. Floating types convert between f4 and f8; integer types
/// accept any integer or bool file. `expected` (optional) is the shape the caller needs, -1 for
/// "any": a mismatch names the field and both shapes. A file shorter than its header promises
/// is reported as truncated with both byte counts. With `check` (the manifest's entry for the
/// file), its size and CRC-32C are verified too, after the structural checks.
template <class T>
npy_array<T> read_npy(const std::filesystem::path& file, const std::string& field,
                      const std::vector<std::int64_t>& expected = {},
                      const file_entry* check = nullptr) {
  const std::string name = file.string();
  if (!std::filesystem::exists(file)) throw data_error(name, field, "file is missing");
  std::ifstream in(file, std::ios::binary);
  if (!in) throw data_error(name, field, "cannot open");
  const npy_header h = read_npy_header(in, name, field);
  if (!expected.empty()) {
    bool ok = expected.size() == h.shape.size();
    for (std::size_t i = 0; ok && i < expected.size(); ++i)
      ok = expected[i] < 0 || expected[i] == h.shape[i];
    if (!ok)
      throw data_error(name, field,
                       "dimension mismatch: shape " + detail::shape_string(h.shape) +
                           ", expected " + detail::shape_string(expected) + " (-1: any)");
  }
  constexpr bool want_float = std::is_floating_point_v<T>;
  const bool file_float = h.type == dtype::f4 || h.type == dtype::f8;
  if (want_float != file_float)
    throw data_error(name, field,
                     std::string("dtype ") + detail::descr(h.type) + " cannot be read as " +
                         (want_float ? "floating point" : "integer"));
  for (auto d : h.shape)
    if (d < 0 || (d > 0 && static_cast<std::uint64_t>(d) > (std::uint64_t{1} << 40)))
      throw data_error(name, field,
                       "implausible dimension " + std::to_string(d) + " in shape " +
                           detail::shape_string(h.shape));
  const auto n = static_cast<std::size_t>(h.element_count());
  const std::size_t bytes = n * detail::item_size(h.type);
  const auto size = static_cast<std::size_t>(std::filesystem::file_size(file));
  if (size < h.data_offset + bytes)
    throw data_error(name, field,
                     "truncated: the header promises " + std::to_string(bytes) +
                         " data bytes for shape " + detail::shape_string(h.shape) +
                         ", the file has " +
                         std::to_string(size > h.data_offset ? size - h.data_offset : 0));
  std::vector<char> raw(bytes);
  if (bytes > 0) {
    in.seekg(static_cast<std::streamoff>(h.data_offset));
    in.read(raw.data(), static_cast<std::streamsize>(bytes));
  }
  npy_array<T> out;
  out.shape = h.shape;
  switch (h.type) {
    case dtype::f4:
      detail::convert_into<T, float>(out.data, raw.data(), n);
      break;
    case dtype::f8:
      detail::convert_into<T, double>(out.data, raw.data(), n);
      break;
    case dtype::i1:
      detail::convert_into<T, std::int8_t>(out.data, raw.data(), n);
      break;
    case dtype::u1:
    case dtype::b1:
      detail::convert_into<T, std::uint8_t>(out.data, raw.data(), n);
      break;
    case dtype::i4:
      detail::convert_into<T, std::int32_t>(out.data, raw.data(), n);
      break;
    case dtype::i8:
      detail::convert_into<T, std::int64_t>(out.data, raw.data(), n);
      break;
  }
  if (check) verify_file(file, field, *check);
  return out;
}

}  // namespace io
PLARE_END_NAMESPACE
