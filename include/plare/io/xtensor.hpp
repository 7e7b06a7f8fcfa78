// SPDX-License-Identifier: MIT
/// @file io/xtensor.hpp
/// @brief xtensor adaptors for plare's npy arrays (`xt::xarray` with the file's shape).
#pragma once

#include <xtensor/xadapt.hpp>
#include <xtensor/xarray.hpp>

#include "plare/io/npy.hpp"

PLARE_BEGIN_NAMESPACE
namespace io {

/// An npy array as an xt::xarray<T> of the file's shape (row-major, as numpy).
template <class T>
xt::xarray<T> to_xarray(const npy_array<T>& a) {
  std::vector<std::size_t> shape(a.shape.begin(), a.shape.end());
  return xt::adapt(a.data, shape);
}

/// Reads `file` (checked as read_npy does) into an xt::xarray<T>.
template <class T>
xt::xarray<T> load_xarray(const std::filesystem::path& file, const std::string& field = {}) {
  return to_xarray(read_npy<T>(file, field));
}

}  // namespace io
PLARE_END_NAMESPACE
