// SPDX-License-Identifier: MIT
/// @file xtensor/xarray.hpp
/// @brief xtensor adaptors for plare's npy arrays (`xt::xarray` with the file's shape): the one
///        part of plare that needs xtensor, so it is its own component, plare::xtensor.
#pragma once

#if !defined(PLARE_HAS_XTENSOR)
#error \
    "plare/xtensor/xarray.hpp needs the plare::xtensor CMake target (it defines PLARE_HAS_XTENSOR; libxtensor-dev)"
#endif

#include <xtensor/xadapt.hpp>
#include <xtensor/xarray.hpp>

#include "plare/io/npy.hpp"

PLARE_BEGIN_NAMESPACE
namespace xtensor {
/// `detail::` names the same internals in every component: this one's and plare::core's.
namespace detail {
using namespace ::plare::detail;
}  // namespace detail

/// An npy array as an xt::xarray<T> of the file's shape (row-major, as numpy).
template <class T>
xt::xarray<T> to_xarray(const io::npy_array<T>& a) {
  std::vector<std::size_t> shape(a.shape.begin(), a.shape.end());
  return xt::adapt(a.data, shape);
}

/// Reads `file` (checked as read_npy does) into an xt::xarray<T>.
template <class T>
xt::xarray<T> load_xarray(const std::filesystem::path& file, const std::string& field = {}) {
  return to_xarray(io::read_npy<T>(file, field));
}

}  // namespace xtensor
PLARE_END_NAMESPACE
