// SPDX-License-Identifier: MIT
/// @file vision/composite.hpp
/// @brief PLARE's "video clip" image: a segment's frames side by side on one white canvas, each
///        with a thin border and a caption under it (algorithm.md D.2), drawn with our own code.
///
/// For n frames of w x h (PLARE: three of 200 x 200, giving 310 x 670):
/// - an inner canvas of (h + 80) x (w n + 10 (n - 1) + 20), white;
/// - frame i at row 30, column 10 (i + 1) + w i, with a 1-px black border just outside it (the
///   frame's own pixels are kept, so a reader can cut them out again exactly);
/// - a 3-px black outer frame: the top rows 0-2, the left and right 3 columns down to row h + 69,
///   and rows h + 70 .. h + 72 as the bottom line;
/// - the caption "Timestep i" (the frame's position, as PLARE writes it, not the step) at
///   (30 + (w + 10) i, h + 35) in the built-in 5 x 7 font at scale 3 (about FreeMono 28's size);
/// - a white margin of 15 px on every side.
#pragma once

#include <algorithm>
#include <cstring>
#include <string>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/core/image.hpp"
#include "plare/vision/font.hpp"

PLARE_BEGIN_NAMESPACE

/// Where the pieces of a composite lie.
struct composite_layout {
  int frame_width = 0, frame_height = 0, frames = 0;
  static constexpr int margin = 15;  ///< white pad on every side
  static constexpr int top = 30;     ///< first frame row inside the inner canvas
  static constexpr int gap = 10;     ///< between frames, and before the first
  static constexpr int caption_scale = 3;

  int inner_width() const noexcept { return frame_width * frames + gap * (frames - 1) + 2 * gap; }
  int inner_height() const noexcept { return frame_height + 80; }
  int width() const noexcept { return inner_width() + 2 * margin; }
  int height() const noexcept { return inner_height() + 2 * margin; }
  /// Top-left corner of frame i in the final image.
  int frame_x(int i) const noexcept { return margin + gap * (i + 1) + frame_width * i; }
  int frame_y() const noexcept { return margin + top; }
  int caption_x(int i) const noexcept { return margin + 30 + (frame_width + gap) * i; }
  int caption_y() const noexcept { return margin + frame_height + 35; }
};

namespace detail {
inline void fill_rect(rgb_image& img, int x0, int y0, int x1, int y1,
                      std::uint8_t v) {  // [x0, x1) x [y0, y1)
  x0 = std::max(x0, 0), y0 = std::max(y0, 0), x1 = std::min(x1, img.width),
  y1 = std::min(y1, img.height);
  for (int y = y0; y < y1; ++y)
    for (int x = x0; x < x1; ++x) {
      auto* p = img.at(x, y);
      p[0] = p[1] = p[2] = v;
    }
}
}  // namespace detail

/// The composite of `frames` (all of one size). @throws usage_error if they are empty or differ.
inline rgb_image composite(const std::vector<rgb_image>& frames) {
  detail::require(!frames.empty(), "images", "a composite needs at least one frame");
  composite_layout L{frames[0].width, frames[0].height, static_cast<int>(frames.size())};
  for (const auto& f : frames)
    detail::require(f.width == L.frame_width && f.height == L.frame_height, "images", [&] {
      return "composite frames differ in size: " + std::to_string(f.width) + "x" +
             std::to_string(f.height) + " and " + std::to_string(L.frame_width) + "x" +
             std::to_string(L.frame_height);
    });
  rgb_image img(L.width(), L.height(), 255);
  const int m = L.margin, W = L.inner_width(), H = L.inner_height();
  // outer frame: top 3 rows, side columns down to row H - 11, bottom line rows H - 10 .. H - 8
  detail::fill_rect(img, m, m, m + W, m + 3, 0);
  detail::fill_rect(img, m, m, m + 3, m + H - 10, 0);
  detail::fill_rect(img, m + W - 3, m, m + W, m + H - 10, 0);
  detail::fill_rect(img, m, m + H - 10, m + W, m + H - 7, 0);
  for (int i = 0; i < L.frames; ++i) {
    const int x = L.frame_x(i), y = L.frame_y();
    detail::fill_rect(img, x - 1, y - 1, x + L.frame_width + 1, y + L.frame_height + 1,
                      0);  // border
    const auto& f = frames[static_cast<std::size_t>(i)];
    const std::size_t row = static_cast<std::size_t>(L.frame_width) * 3;
    for (int r = 0; r < L.frame_height; ++r) std::memcpy(img.at(x, y + r), f.at(0, r), row);
    draw_text(img, L.caption_x(i), L.caption_y(), "Timestep " + std::to_string(i), L.caption_scale);
  }
  return img;
}

/// Frame i cut out of a composite made by `composite` (what a reader of the image sees of it).
inline rgb_image composite_frame(const rgb_image& img, const composite_layout& L, int i) {
  rgb_image f(L.frame_width, L.frame_height);
  if (img.width != L.width() || img.height != L.height())
    throw usage_error("images",
                      "a " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                          " image is not a composite of this layout (" + std::to_string(L.width()) +
                          "x" + std::to_string(L.height()) + ")");
  const std::size_t row = static_cast<std::size_t>(L.frame_width) * 3;
  for (int r = 0; r < L.frame_height; ++r)
    std::memcpy(f.at(0, r), img.at(L.frame_x(i), L.frame_y() + r), row);
  return f;
}

PLARE_END_NAMESPACE
