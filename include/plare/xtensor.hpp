// SPDX-License-Identifier: MIT
/// @file xtensor.hpp
/// @brief The plare::xtensor component in one include: npy arrays as `xt::xarray`. Link
///        plare::xtensor (it needs plare::io and libxtensor-dev).
#pragma once

#if !defined(PLARE_HAS_XTENSOR)
#error "plare/xtensor.hpp needs the plare::xtensor CMake target (it defines PLARE_HAS_XTENSOR)"
#endif

#include "plare/xtensor/xarray.hpp"
