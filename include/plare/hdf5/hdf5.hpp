// SPDX-License-Identifier: MIT
/// @file hdf5/hdf5.hpp
/// @brief A small typed layer over the HDF5 C library: open a file for reading, read a
///        numeric dataset (any float, integer, bool/enum type) with errors naming the file and
///        the dataset path, and build a file in memory (the core driver) whose bytes are then
///        written durably (temporary file, fsync, rename).
#pragma once

#if !defined(PLARE_HAS_HDF5)
#error \
    "plare/hdf5/hdf5.hpp needs the plare::hdf5 CMake target (it defines PLARE_HAS_HDF5; libhdf5-dev)"
#endif

#include <hdf5.h>

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/io/durable.hpp"
#include "plare/io/npy.hpp"

PLARE_BEGIN_NAMESPACE
namespace hdf5 {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

namespace detail {
/// An HDF5 identifier closed at scope exit.
class h5id {
 public:
  using closer = herr_t (*)(hid_t);
  h5id() = default;
  h5id(hid_t id, closer c) : id_(id), close_(c) {}
  h5id(const h5id&) = delete;
  h5id& operator=(const h5id&) = delete;
  h5id(h5id&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  h5id& operator=(h5id&& o) noexcept {
    if (this != &o) {
      reset();
      id_ = o.id_;
      close_ = o.close_;
      o.id_ = -1;
    }
    return *this;
  }
  ~h5id() { reset(); }
  void reset() noexcept {
    if (id_ >= 0 && close_) close_(id_);
    id_ = -1;
  }
  hid_t get() const noexcept { return id_; }
  explicit operator bool() const noexcept { return id_ >= 0; }

 private:
  hid_t id_ = -1;
  closer close_ = nullptr;
};

/// HDF5 prints its error stack to stderr by default; plare reports its own errors instead.
struct quiet_hdf5 {
  H5E_auto2_t func = nullptr;
  void* data = nullptr;
  quiet_hdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func, &data);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  ~quiet_hdf5() { H5Eset_auto2(H5E_DEFAULT, func, data); }
  quiet_hdf5(const quiet_hdf5&) = delete;
  quiet_hdf5& operator=(const quiet_hdf5&) = delete;
};
}  // namespace detail

/// A numeric HDF5 dataset read as T: its values (C order) and its shape.
template <class T>
using h5_array = io::npy_array<T>;

/// An HDF5 file open for reading. Errors name the file and the dataset (or group) path.
class h5_reader {
 public:
  /// @throws data_error when `file` is missing or not an HDF5 file.
  explicit h5_reader(const std::filesystem::path& file) : file_(file.string()) {
    detail::quiet_hdf5 quiet;
    std::error_code ec;
    if (!std::filesystem::exists(file, ec)) throw data_error(file_, "", "file is missing");
    if (std::filesystem::is_directory(file, ec))
      throw data_error(file_, "", "is a directory, not an HDF5 file");
    if (H5Fis_hdf5(file_.c_str()) <= 0)
      throw data_error(file_, "", "not an HDF5 file (no HDF5 signature)");
    const hid_t f = H5Fopen(file_.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    if (f < 0) throw data_error(file_, "", "cannot open as HDF5 (damaged or truncated?)");
    f_ = detail::h5id(f, H5Fclose);
  }

  const std::string& file() const noexcept { return file_; }
  hid_t id() const noexcept { return f_.get(); }

  /// Whether `path` ("/a/b") names an object (every link on the way exists).
  bool exists(const std::string& path) const {
    detail::quiet_hdf5 quiet;
    std::string at;
    std::size_t pos = 1;
    while (pos <= path.size()) {
      const auto next = path.find('/', pos);
      at = path.substr(0, next == std::string::npos ? path.size() : next);
      if (H5Lexists(f_.get(), at.c_str(), H5P_DEFAULT) <= 0) return false;
      if (next == std::string::npos) break;
      pos = next + 1;
    }
    return true;
  }
  /// Whether `path` is a group.
  bool is_group(const std::string& path) const {
    detail::quiet_hdf5 quiet;
    if (!exists(path)) return false;
    H5O_info_t info;
    if (H5Oget_info_by_name(f_.get(), path.c_str(), &info, H5P_DEFAULT) < 0) return false;
    return info.type == H5O_TYPE_GROUP;
  }

  /// The names of the links in group `path`.
  std::vector<std::string> children(const std::string& path) const {
    detail::quiet_hdf5 quiet;
    const hid_t g = H5Gopen2(f_.get(), path.c_str(), H5P_DEFAULT);
    if (g < 0) throw data_error(file_, path, "cannot open group");
    detail::h5id gi(g, H5Gclose);
    H5G_info_t info;
    if (H5Gget_info(g, &info) < 0) throw data_error(file_, path, "cannot list group");
    std::vector<std::string> out;
    for (hsize_t i = 0; i < info.nlinks; ++i) {
      const ssize_t n =
          H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      if (n < 0) throw data_error(file_, path, "cannot read link " + std::to_string(i));
      std::string name(static_cast<std::size_t>(n), '\0');
      H5Lget_name_by_idx(g, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(),
                         static_cast<std::size_t>(n) + 1, H5P_DEFAULT);
      out.push_back(std::move(name));
    }
    return out;
  }

  /// Dataset `path` as T. Floating T reads float datasets (HDF5 converts f4 <-> f8); integer T
  /// reads integer, bool (h5py's enum) and enum datasets. `expected`: the shape the caller needs,
  /// -1 for any dimension. @throws data_error naming the file and `path`.
  template <class T>
  h5_array<T> read(const std::string& path, const std::vector<std::int64_t>& expected = {}) const {
    detail::quiet_hdf5 quiet;
    if (!exists(path)) throw data_error(file_, path, "missing");
    if (is_group(path))
      throw data_error(file_, path, "is a group, not a dataset (dict spaces are not supported)");
    const hid_t d = H5Dopen2(f_.get(), path.c_str(), H5P_DEFAULT);
    if (d < 0) throw data_error(file_, path, "cannot open dataset");
    detail::h5id di(d, H5Dclose);
    detail::h5id space(H5Dget_space(d), H5Sclose);
    detail::h5id type(H5Dget_type(d), H5Tclose);
    if (!space || !type) throw data_error(file_, path, "cannot read its dataspace or type");
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0) throw data_error(file_, path, "not a simple dataspace");
    std::vector<hsize_t> dims(static_cast<std::size_t>(rank));
    if (rank > 0) H5Sget_simple_extent_dims(space.get(), dims.data(), nullptr);
    h5_array<T> out;
    // the element count without wrapping: a wrapped product would size the buffer that
    // H5Dread (H5S_ALL: the whole extent) then overruns
    std::size_t n = 1;
    bool overflow = false;
    for (auto x : dims) {
      out.shape.push_back(x > static_cast<hsize_t>(INT64_MAX) ? INT64_MAX
                                                              : static_cast<std::int64_t>(x));
      overflow |= __builtin_mul_overflow(n, static_cast<std::size_t>(x), &n);
    }
    if (overflow)
      throw data_error(file_, path,
                       "implausibly large (shape " + io::detail::shape_string(out.shape) + ")");
    if (!expected.empty()) {
      bool ok = expected.size() == out.shape.size();
      for (std::size_t i = 0; ok && i < expected.size(); ++i)
        ok = expected[i] < 0 || expected[i] == out.shape[i];
      if (!ok)
        throw data_error(file_, path,
                         "has shape " + io::detail::shape_string(out.shape) + ", expected " +
                             io::detail::shape_string(expected) + " (-1: any)");
    }
    if (n > (std::size_t{1} << 36))
      throw data_error(file_, path, "implausibly large (" + std::to_string(n) + " elements)");
    const H5T_class_t cls = H5Tget_class(type.get());
    constexpr bool want_float = std::is_floating_point_v<T>;
    const char* kind = cls == H5T_FLOAT      ? "float"
                       : cls == H5T_INTEGER  ? "integer"
                       : cls == H5T_ENUM     ? "enum/bool"
                       : cls == H5T_STRING   ? "string"
                       : cls == H5T_COMPOUND ? "compound"
                                             : "non-numeric";
    if (want_float ? cls != H5T_FLOAT : (cls != H5T_INTEGER && cls != H5T_ENUM))
      throw data_error(file_, path,
                       std::string("has ") + kind + " elements, expected " +
                           (want_float ? "float" : "integer or bool"));
    if (n == 0) {
      out.data.clear();
      return out;
    }
    // a dataset's extent is a number in its header: the values must be stored too before that
    // much memory is allocated (deflate, HDF5's usual filter, compresses at most 1032:1; a
    // dataset never written reads as fill values, which no Minari or D4RL file has)
    const auto stored = static_cast<double>(H5Dget_storage_size(d));
    const double logical = static_cast<double>(n) * static_cast<double>(H5Tget_size(type.get()));
    if (logical > 1100.0 * stored + double(1 << 20))
      throw data_error(
          file_, path,
          "declares " + std::to_string(n) + " elements (" +
              std::to_string(static_cast<std::uint64_t>(logical)) + " bytes) but stores " +
              std::to_string(static_cast<std::uint64_t>(stored)) + " bytes (damaged file?)");
    out.data.resize(n);
    herr_t r;
    if constexpr (want_float) {
      r = H5Dread(d, std::is_same_v<T, float> ? H5T_NATIVE_FLOAT : H5T_NATIVE_DOUBLE, H5S_ALL,
                  H5S_ALL, H5P_DEFAULT, out.data.data());
    } else {
      // integers and enums: read the stored values as 64-bit integers (an enum through its base
      // type)
      detail::h5id base(cls == H5T_ENUM ? H5Tget_super(type.get()) : H5Tcopy(type.get()), H5Tclose);
      const bool is_signed = H5Tget_sign(base.get()) == H5T_SGN_2;
      const std::size_t size = H5Tget_size(base.get());
      if (size != 1 && size != 2 && size != 4 && size != 8)
        throw data_error(file_, path,
                         "integers of " + std::to_string(size) + " bytes are not supported");
      detail::h5id mem(H5Tget_native_type(type.get(), H5T_DIR_ASCEND), H5Tclose);
      // H5Dread writes n values of the memory type: its size is the buffer's stride
      if (!mem || H5Tget_size(mem.get()) != size)
        throw data_error(
            file_, path,
            "its integer type has no native type of " + std::to_string(size) + " bytes");
      std::vector<unsigned char> raw(n * size);
      r = H5Dread(d, mem.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, raw.data());
      for (std::size_t i = 0; r >= 0 && i < n; ++i) {
        std::int64_t v = 0;
        const unsigned char* p = raw.data() + i * size;
        switch (size) {
          case 1:
            v = is_signed ? static_cast<std::int64_t>(static_cast<std::int8_t>(p[0])) : p[0];
            break;
          case 2: {
            std::int16_t s;
            std::uint16_t u;
            std::memcpy(&s, p, 2);
            std::memcpy(&u, p, 2);
            v = is_signed ? s : u;
            break;
          }
          case 4: {
            std::int32_t s;
            std::uint32_t u;
            std::memcpy(&s, p, 4);
            std::memcpy(&u, p, 4);
            v = is_signed ? s : u;
            break;
          }
          case 8:
            std::memcpy(&v, p, 8);
            break;
          default:
            throw data_error(file_, path,
                             "integers of " + std::to_string(size) + " bytes are not supported");
        }
        out.data[i] = static_cast<T>(v);
      }
    }
    if (r < 0) throw data_error(file_, path, "cannot read its values (damaged or truncated file?)");
    return out;
  }

  /// The integer attribute `name` of object `path`, if there is one.
  std::optional<std::int64_t> int_attribute(const std::string& path,
                                            const std::string& name) const {
    detail::quiet_hdf5 quiet;
    auto found = open_attribute(path, name);
    if (!found) return std::nullopt;
    const detail::h5id& a = *found;
    if (!a) throw data_error(file_, path + "@" + name, "cannot open attribute");
    detail::h5id t(H5Aget_type(a.get()), H5Tclose);
    if (H5Tget_class(t.get()) != H5T_INTEGER)
      throw data_error(file_, path + "@" + name, "is not an integer attribute");
    std::int64_t v = 0;
    if (H5Aread(a.get(), H5T_NATIVE_INT64, &v) < 0)
      throw data_error(file_, path + "@" + name, "cannot read attribute");
    return v;
  }

  /// The string attribute `name` of object `path`, if there is one.
  std::optional<std::string> string_attribute(const std::string& path,
                                              const std::string& name) const {
    detail::quiet_hdf5 quiet;
    auto found = open_attribute(path, name);
    if (!found) return std::nullopt;
    const detail::h5id& a = *found;
    detail::h5id t(H5Aget_type(a.get()), H5Tclose);
    if (!a || H5Tget_class(t.get()) != H5T_STRING) return std::nullopt;
    if (H5Tis_variable_str(t.get()) > 0) {
      char* s = nullptr;
      detail::h5id mt(H5Tcopy(H5T_C_S1), H5Tclose);
      H5Tset_size(mt.get(), H5T_VARIABLE);
      H5Tset_cset(mt.get(), H5Tget_cset(t.get()));
      if (H5Aread(a.get(), mt.get(), &s) < 0 || !s) return std::nullopt;
      std::string out = s;
      H5free_memory(s);
      return out;
    }
    const std::size_t size = H5Tget_size(t.get());
    std::string out(size, '\0');
    if (H5Aread(a.get(), t.get(), out.data()) < 0) return std::nullopt;
    out.resize(std::strlen(out.c_str()));
    return out;
  }

 private:
  /// The attribute `name` of object `path`, opened (an invalid id when it is there but will not
  /// open: the callers say what that means for them), or nothing when there is no such attribute.
  std::optional<detail::h5id> open_attribute(const std::string& path,
                                             const std::string& name) const {
    if (H5Aexists_by_name(f_.get(), path.c_str(), name.c_str(), H5P_DEFAULT) <= 0)
      return std::nullopt;
    return detail::h5id(
        H5Aopen_by_name(f_.get(), path.c_str(), name.c_str(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  }

  std::string file_;
  detail::h5id f_;
};

/// Builds an HDF5 file in memory (the core driver, no backing store); `bytes()` is the file.
class h5_writer {
 public:
  h5_writer() {
    detail::quiet_hdf5 quiet;
    detail::h5id fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
    H5Pset_fapl_core(fapl.get(), 1 << 20, 0);
    const hid_t f = H5Fcreate("plare-in-memory.hdf5", H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get());
    if (f < 0) throw error("cannot create an in-memory HDF5 file");
    f_ = detail::h5id(f, H5Fclose);
  }

  void group(const std::string& path) {
    detail::h5id g(H5Gcreate2(f_.get(), path.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                   H5Gclose);
    if (!g) throw error("cannot create HDF5 group " + path);
  }

  /// A float dataset (C order) of `shape` at `path`.
  template <class T>
  void dataset(const std::string& path, const std::vector<T>& data,
               const std::vector<std::int64_t>& shape) {
    static_assert(std::is_same_v<T, float> || std::is_same_v<T, double> ||
                  std::is_same_v<T, std::int64_t>);
    const hid_t t = std::is_same_v<T, float>    ? H5T_NATIVE_FLOAT
                    : std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE
                                                : H5T_NATIVE_INT64;
    write_dataset(path, t, data.data(), data.size(), shape);
  }

  /// A bool dataset the way h5py stores numpy bools: an int8 enum {FALSE = 0, TRUE = 1}.
  void bool_dataset(const std::string& path, const std::vector<std::uint8_t>& data) {
    detail::h5id t(H5Tenum_create(H5T_NATIVE_INT8), H5Tclose);
    const std::int8_t f = 0, tr = 1;
    H5Tenum_insert(t.get(), "FALSE", &f);
    H5Tenum_insert(t.get(), "TRUE", &tr);
    std::vector<std::int8_t> v(data.begin(), data.end());
    write_dataset(path, t.get(), v.data(), v.size(), {static_cast<std::int64_t>(v.size())});
  }

  void attribute(const std::string& path, const std::string& name, std::int64_t v) {
    detail::h5id s(H5Screate(H5S_SCALAR), H5Sclose);
    detail::h5id a(H5Acreate_by_name(f_.get(), path.c_str(), name.c_str(), H5T_NATIVE_INT64,
                                     s.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                   H5Aclose);
    if (!a || H5Awrite(a.get(), H5T_NATIVE_INT64, &v) < 0)
      throw error("cannot write HDF5 attribute " + path + "@" + name);
  }
  void attribute(const std::string& path, const std::string& name, const std::string& v) {
    detail::h5id t(H5Tcopy(H5T_C_S1), H5Tclose);
    H5Tset_size(t.get(), H5T_VARIABLE);
    H5Tset_cset(t.get(), H5T_CSET_UTF8);
    detail::h5id s(H5Screate(H5S_SCALAR), H5Sclose);
    detail::h5id a(H5Acreate_by_name(f_.get(), path.c_str(), name.c_str(), t.get(), s.get(),
                                     H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
                   H5Aclose);
    const char* c = v.c_str();
    if (!a || H5Awrite(a.get(), t.get(), &c) < 0)
      throw error("cannot write HDF5 attribute " + path + "@" + name);
  }

  /// The file's bytes (flushed).
  std::string bytes() {
    H5Fflush(f_.get(), H5F_SCOPE_GLOBAL);
    const ssize_t n = H5Fget_file_image(f_.get(), nullptr, 0);
    if (n < 0) throw error("cannot take the image of an in-memory HDF5 file");
    std::string out(static_cast<std::size_t>(n), '\0');
    if (H5Fget_file_image(f_.get(), out.data(), out.size()) < 0)
      throw error("cannot take the image of an in-memory HDF5 file");
    return out;
  }

 private:
  void write_dataset(const std::string& path, hid_t type, const void* data, std::size_t n,
                     const std::vector<std::int64_t>& shape) {
    io::check_npy_shape(n, shape, path);
    std::vector<hsize_t> dims(shape.begin(), shape.end());
    detail::h5id s(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose);
    detail::h5id d(
        H5Dcreate2(f_.get(), path.c_str(), type, s.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
        H5Dclose);
    if (!d || (n > 0 && H5Dwrite(d.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data) < 0))
      throw error("cannot write HDF5 dataset " + path);
  }
  detail::h5id f_;
};

}  // namespace hdf5
PLARE_END_NAMESPACE
