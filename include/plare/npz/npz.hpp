// SPDX-License-Identifier: MIT
/// @file npz/npz.hpp
/// @brief NumPy `.npz` archives (a zip of `.npy` members, as `np.savez` / `np.savez_compressed`
///        write them) through libzip: read any member into a typed array with errors naming the
///        archive and the member, and write a compressed archive durably.
///
/// Members are decoded in memory with plare's own npy header parser (io/npy.hpp), so a member
/// that is truncated, of another dtype or of another shape than the caller needs fails with the
/// same kind of message as a `.npy` file on disk: `ARCHIVE: field 'MEMBER.npy': what`.
#pragma once

#if !defined(PLARE_HAS_NPZ)
#error "plare/npz/npz.hpp needs the plare::npz CMake target (it defines PLARE_HAS_NPZ; libzip-dev)"
#endif

#include <zip.h>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <deque>
#include <filesystem>
#include <memory>
#include <span>
#include <sstream>
#include <string>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/io/durable.hpp"
#include "plare/io/npy.hpp"

PLARE_BEGIN_NAMESPACE
namespace npz {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

namespace detail {
inline std::string zip_error_text(int code) {
  zip_error_t e;
  zip_error_init_with_code(&e, code);
  std::string s = zip_error_strerror(&e);
  zip_error_fini(&e);
  return s;
}

/// Decodes the npy bytes of one member into T (same checks as io::read_npy).
template <class T>
io::npy_array<T> decode_npy(const std::string& bytes, const std::string& archive,
                            const std::string& member, const std::vector<std::int64_t>& expected) {
  std::istringstream in(bytes);
  const io::npy_header h = io::read_npy_header(in, archive, member);
  if (!expected.empty()) {
    bool ok = expected.size() == h.shape.size();
    for (std::size_t i = 0; ok && i < expected.size(); ++i)
      ok = expected[i] < 0 || expected[i] == h.shape[i];
    if (!ok)
      throw data_error(archive, member,
                       "dimension mismatch: shape " + io::detail::shape_string(h.shape) +
                           ", expected " + io::detail::shape_string(expected) + " (-1: any)");
  }
  constexpr bool want_float = std::is_floating_point_v<T>;
  const bool member_float = h.type == io::dtype::f4 || h.type == io::dtype::f8;
  if (want_float != member_float)
    throw data_error(archive, member,
                     std::string("dtype ") + io::detail::descr(h.type) + " cannot be read as " +
                         (want_float ? "floating point" : "integer"));
  for (auto d : h.shape)
    if (d < 0 || (d > 0 && static_cast<std::uint64_t>(d) > (std::uint64_t{1} << 40)))
      throw data_error(archive, member,
                       "implausible dimension " + std::to_string(d) + " in shape " +
                           io::detail::shape_string(h.shape));
  const auto n = static_cast<std::size_t>(h.element_count());
  const std::size_t want = n * io::detail::item_size(h.type);
  const std::size_t have = bytes.size() > h.data_offset ? bytes.size() - h.data_offset : 0;
  if (have < want)
    throw data_error(archive, member,
                     "truncated: the header promises " + std::to_string(want) +
                         " data bytes for shape " + io::detail::shape_string(h.shape) +
                         ", the member has " + std::to_string(have));
  const char* p = bytes.data() + h.data_offset;
  io::npy_array<T> out;
  out.shape = h.shape;
  switch (h.type) {
    case io::dtype::f4:
      io::detail::convert_into<T, float>(out.data, p, n);
      break;
    case io::dtype::f8:
      io::detail::convert_into<T, double>(out.data, p, n);
      break;
    case io::dtype::i1:
      io::detail::convert_into<T, std::int8_t>(out.data, p, n);
      break;
    case io::dtype::u1:
    case io::dtype::b1:
      io::detail::convert_into<T, std::uint8_t>(out.data, p, n);
      break;
    case io::dtype::i4:
      io::detail::convert_into<T, std::int32_t>(out.data, p, n);
      break;
    case io::dtype::i8:
      io::detail::convert_into<T, std::int64_t>(out.data, p, n);
      break;
  }
  return out;
}
}  // namespace detail

/// An `.npz` archive open for reading. Keys are the member names without `.npy` (CPL's nested
/// keys keep their `.` separator: `obs.image`).
class npz_reader {
 public:
  /// @throws data_error naming `file` when it is missing, unreadable or not a zip archive.
  explicit npz_reader(const std::filesystem::path& file) : file_(file.string()) {
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) throw data_error(file_, "", "file is missing");
    if (std::filesystem::is_directory(file, ec))
      throw data_error(file_, "", "is a directory, not an .npz archive");
    int code = 0;
    zip_t* z = zip_open(file_.c_str(), ZIP_RDONLY | ZIP_CHECKCONS, &code);
    if (!z) {
      if (code == ZIP_ER_NOZIP)
        throw data_error(
            file_, "",
            "not a zip archive (an .npz is one, as np.savez_compressed writes it; "
            "a truncated archive has lost its central directory and is not one either)");
      throw data_error(file_, "", "cannot open as a zip archive: " + detail::zip_error_text(code));
    }
    zip_.reset(z);
    const zip_int64_t n = zip_get_num_entries(z, 0);
    for (zip_int64_t i = 0; i < n; ++i) {
      const char* name = zip_get_name(z, static_cast<zip_uint64_t>(i), 0);
      if (!name) continue;
      std::string s = name;
      if (s.size() > 4 && s.compare(s.size() - 4, 4, ".npy") == 0)
        keys_.push_back(s.substr(0, s.size() - 4));
    }
    std::sort(keys_.begin(), keys_.end());
  }

  const std::string& file() const noexcept { return file_; }
  /// The member names without `.npy`, sorted.
  const std::vector<std::string>& keys() const noexcept { return keys_; }
  bool contains(const std::string& key) const {
    return std::binary_search(keys_.begin(), keys_.end(), key);
  }

  /// The raw bytes of member `key.npy` (its first `limit` bytes when a limit is given, without
  /// the CRC check). @throws data_error naming the archive and the member.
  std::string member_bytes(const std::string& key, std::size_t limit = std::string::npos) const {
    const std::string member = key + ".npy";
    zip_stat_t st;
    zip_stat_init(&st);
    if (zip_stat(zip_.get(), member.c_str(), 0, &st) != 0)
      throw data_error(file_, member, "no such member (the archive holds " + list_keys() + ")");
    if ((st.valid & ZIP_STAT_SIZE) == 0)
      throw data_error(file_, member, "the archive does not record its size");
    if (st.size > (std::uint64_t{1} << 40))
      throw data_error(file_, member, "implausible size " + std::to_string(st.size));
    zip_file_t* f = zip_fopen(zip_.get(), member.c_str(), 0);
    if (!f)
      throw data_error(file_, member, std::string("cannot open: ") + zip_strerror(zip_.get()));
    // the size is what the archive says, not what it holds: read in chunks, so that a member
    // claiming 2 GB in a 300-byte archive costs what it has (issue 22's fuzzer: an OOM before)
    const std::size_t want = std::min(static_cast<std::size_t>(st.size), limit);
    const bool whole = want == static_cast<std::size_t>(st.size);
    std::string out;
    out.reserve(std::min(want, std::size_t{1} << 20));
    std::size_t got = 0;
    std::string failure;
    std::vector<char> chunk(std::min(want, std::size_t{1} << 20));
    while (got < want) {
      const zip_int64_t r = zip_fread(f, chunk.data(), std::min(chunk.size(), want - got));
      if (r < 0) {
        failure = zip_file_strerror(f);
        break;
      }
      if (r == 0) break;
      out.append(chunk.data(), static_cast<std::size_t>(r));
      got += static_cast<std::size_t>(r);
    }
    if (whole && failure.empty() && got == want) {
      // the CRC is checked once the whole member is read: one more read reaches the end
      char probe;
      if (zip_fread(f, &probe, 1) < 0) failure = zip_file_strerror(f);
    }
    const int closed = zip_fclose(f);
    if (!failure.empty())
      throw data_error(file_, member,
                       "cannot decompress (damaged or truncated member): " + failure);
    if (got != want)
      throw data_error(
          file_, member,
          "truncated member: " + std::to_string(got) + " of " + std::to_string(want) + " bytes");
    if (closed != 0)
      throw data_error(file_, member, "damaged member: " + detail::zip_error_text(closed));
    return out;
  }

  /// Member `key` as an array of T (floating types convert between f4 and f8; integer types
  /// accept any integer or bool member). `expected`: the shape the caller needs, -1 for any.
  template <class T>
  io::npy_array<T> read(const std::string& key,
                        const std::vector<std::int64_t>& expected = {}) const {
    return detail::decode_npy<T>(member_bytes(key), file_, key + ".npy", expected);
  }

  /// The header (dtype and shape) of member `key`.
  io::npy_header header(const std::string& key) const {
    const std::string bytes = member_bytes(key, 65536 + 12);  // the longest npy header
    std::istringstream in(bytes);
    return io::read_npy_header(in, file_, key + ".npy");
  }

  std::string list_keys() const {
    std::string s;
    for (const auto& k : keys_) s += (s.empty() ? "" : ", ") + k;
    return s.empty() ? std::string("no .npy members") : s;
  }

 private:
  struct closer {
    void operator()(zip_t* z) const noexcept { zip_discard(z); }
  };
  std::string file_;
  std::unique_ptr<zip_t, closer> zip_;
  std::vector<std::string> keys_;
};

/// Builds an `.npz` archive in memory (deflate-compressed, like `np.savez_compressed`) and
/// writes it durably: a sibling temporary file written and fsynced, renamed into place, the
/// directory fsynced (`io::write_file_atomic`), so a crash never leaves half an archive.
class npz_writer {
 public:
  npz_writer() = default;

  /// Adds member `key.npy` holding `data` (C order) with `shape`.
  template <class T>
  void add(const std::string& key, std::span<const T> data,
           const std::vector<std::int64_t>& shape) {
    io::check_npy_shape(data.size(), shape, key + ".npy");
    std::string bytes = io::npy_header_bytes(io::detail::dtype_of<T>(), shape, key + ".npy");
    bytes.append(reinterpret_cast<const char*>(data.data()), data.size_bytes());
    members_.push_back({key + ".npy", std::move(bytes)});
  }

  /// The archive's bytes.
  std::string bytes() const {
    zip_error_t err;
    zip_error_init(&err);
    zip_source_t* src = zip_source_buffer_create(nullptr, 0, 0, &err);
    if (!src) fail("cannot create an in-memory archive", &err);
    zip_t* z = zip_open_from_source(src, ZIP_TRUNCATE, &err);
    if (!z) {
      zip_source_free(src);
      fail("cannot open an in-memory archive", &err);
    }
    zip_source_keep(src);  // still ours after zip_close, to read the bytes back
    for (const auto& m : members_) {
      zip_source_t* s = zip_source_buffer(z, m.bytes.data(), m.bytes.size(), 0);
      const zip_int64_t idx =
          s ? zip_file_add(z, m.name.c_str(), s, ZIP_FL_ENC_UTF_8 | ZIP_FL_OVERWRITE) : -1;
      if (idx < 0) {
        const std::string what = zip_strerror(z);
        if (s) zip_source_free(s);
        zip_discard(z);
        zip_source_free(src);
        throw error("cannot add " + m.name + " to an npz archive: " + what);
      }
      zip_set_file_compression(z, static_cast<zip_uint64_t>(idx), ZIP_CM_DEFLATE, 0);
    }
    if (zip_close(z) != 0) {
      const std::string what = zip_strerror(z);
      zip_discard(z);
      zip_source_free(src);
      throw error("cannot finish an npz archive: " + what);
    }
    std::string out;
    if (zip_source_open(src) == 0) {
      zip_source_seek(src, 0, SEEK_END);
      const zip_int64_t n = zip_source_tell(src);
      zip_source_seek(src, 0, SEEK_SET);
      out.resize(n > 0 ? static_cast<std::size_t>(n) : 0);
      std::size_t got = 0;
      while (got < out.size()) {
        const zip_int64_t r = zip_source_read(src, out.data() + got, out.size() - got);
        if (r <= 0) break;
        got += static_cast<std::size_t>(r);
      }
      zip_source_close(src);
      out.resize(got);
    }
    zip_source_free(src);
    return out;
  }

  /// Writes the archive to `file` durably (see the class comment).
  void write(const std::filesystem::path& file) const { io::write_file_atomic(file, bytes()); }

 private:
  [[noreturn]] static void fail(const std::string& what, zip_error_t* err) {
    const std::string s = zip_error_strerror(err);
    zip_error_fini(err);
    throw error("" + what + ": " + s);
  }
  struct member {
    std::string name, bytes;
  };
  std::deque<member> members_;
};

}  // namespace npz
PLARE_END_NAMESPACE
