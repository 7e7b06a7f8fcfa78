// SPDX-License-Identifier: MIT
/// @file image.hpp
/// @brief The plare::image component in one include: PNG through libstb, our animated GIF
///        encoder. Link plare::image.
#pragma once

#if !defined(PLARE_HAS_IMAGE)
#error "plare/image.hpp needs the plare::image CMake target (it defines PLARE_HAS_IMAGE)"
#endif

#include "plare/image/gif.hpp"
#include "plare/image/png.hpp"
