// SPDX-License-Identifier: MIT
/// @file hdf5.hpp
/// @brief The plare::hdf5 component in one include: Minari and D4RL HDF5 datasets through the
///        HDF5 C library. Link plare::hdf5.
#pragma once

#if !defined(PLARE_HAS_HDF5)
#error "plare/hdf5.hpp needs the plare::hdf5 CMake target (it defines PLARE_HAS_HDF5)"
#endif

#include "plare/hdf5/hdf5.hpp"
#include "plare/hdf5/minari.hpp"
