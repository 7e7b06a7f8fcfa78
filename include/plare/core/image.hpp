// SPDX-License-Identifier: MIT
/// @file core/image.hpp
/// @brief An 8-bit RGB image, row-major, top row first (what a person sees, what PNG stores).
#pragma once

#include <cstdint>
#include <vector>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

struct rgb_image {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  ///< width * height * 3 bytes, row 0 is the top row

  rgb_image() = default;
  rgb_image(int w, int h, std::uint8_t fill = 0)
      : width(w),
        height(h),
        pixels(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3, fill) {}
  std::uint8_t* at(int x, int y) noexcept {
    return pixels.data() + (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                            static_cast<std::size_t>(x)) *
                               3;
  }
  const std::uint8_t* at(int x, int y) const noexcept {
    return pixels.data() + (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                            static_cast<std::size_t>(x)) *
                               3;
  }
};

PLARE_END_NAMESPACE
