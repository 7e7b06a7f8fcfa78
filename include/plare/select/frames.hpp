// SPDX-License-Identifier: MIT
/// @file select/frames.hpp
/// @brief Frame selectors: which steps of a segment a VLM teacher is shown.
///
/// PLARE renders 8 frames at linspace(0, L-1, 8) (truncated to integers: 0, 9, ..., 63 for
/// L = 64) and keeps indices 0, 4, 7 of them, i.e. t = 0, 36, 63: `plare_frames()`.
/// Every selector returns strictly ascending indices in [0, L); duplicates that short segments
/// would produce are removed.
#pragma once

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include "plare/concepts/frame_selector.hpp"
#include "plare/core/error.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
inline void check_length(index length) {
  if (length <= 0)
    throw usage_error("segment_length",
                      "must be positive to select frames, got " + std::to_string(length));
}
inline std::vector<index> ascending_unique(std::vector<index> v) {
  std::sort(v.begin(), v.end());
  v.erase(std::unique(v.begin(), v.end()), v.end());
  return v;
}
/// numpy's linspace(0, length - 1, k) truncated to integers (the last point is exact).
inline std::vector<index> linspace_indices(index length, index k) {
  std::vector<index> out;
  if (k == 1) return {0};
  const double step = static_cast<double>(length - 1) / static_cast<double>(k - 1);
  for (index i = 0; i < k; ++i)
    out.push_back(i == k - 1 ? length - 1 : static_cast<index>(static_cast<double>(i) * step));
  return out;
}
}  // namespace detail

/// k frames at linspace(0, L-1, k), truncated as numpy's astype(int) does.
struct uniform_frames {
  using frame_selector_concept = frame_selector_tag;
  index count = 3;
  explicit uniform_frames(index k = 3) : count(k) {
    detail::require(k >= 1, "frames",
                    "a uniform selector needs at least 1 frame, got " + std::to_string(k));
  }
  std::vector<index> select(index length) const {
    detail::check_length(length);
    return detail::ascending_unique(detail::linspace_indices(length, count));
  }
  std::string name() const { return "uniform(" + std::to_string(count) + ")"; }
};

/// First, middle ((L-1)/2, rounded down) and last.
struct first_middle_last {
  using frame_selector_concept = frame_selector_tag;
  std::vector<index> select(index length) const {
    detail::check_length(length);
    return detail::ascending_unique({0, (length - 1) / 2, length - 1});
  }
  std::string name() const { return "first-middle-last"; }
};

/// Every step.
struct all_frames {
  using frame_selector_concept = frame_selector_tag;
  std::vector<index> select(index length) const {
    detail::check_length(length);
    std::vector<index> v(static_cast<std::size_t>(length));
    for (index i = 0; i < length; ++i) v[static_cast<std::size_t>(i)] = i;
    return v;
  }
  std::string name() const { return "all"; }
};

/// A user-given list of steps; a step outside the segment is an error naming it.
struct given_frames {
  using frame_selector_concept = frame_selector_tag;
  std::vector<index> steps;
  explicit given_frames(std::vector<index> s) : steps(std::move(s)) {
    detail::require(!steps.empty(), "frames", "the list of frames is empty");
  }
  std::vector<index> select(index length) const {
    detail::check_length(length);
    for (auto s : steps)
      if (s < 0 || s >= length)
        throw usage_error("frames", "frame " + std::to_string(s) + " is outside a segment of " +
                                        std::to_string(length) + " steps");
    return detail::ascending_unique(steps);
  }
  std::string name() const {
    std::string n = "given(";
    for (std::size_t i = 0; i < steps.size(); ++i) {
      if (i) n += ",";
      n += std::to_string(steps[i]);
    }
    return n + ")";
  }
};

/// Picks positions `picks` out of another selector's frames (PLARE keeps 0, 4, 7 of 8).
template <FrameSelector Inner>
struct subset_frames {
  using frame_selector_concept = frame_selector_tag;
  Inner inner;
  std::vector<index> picks;
  subset_frames(Inner in, std::vector<index> p) : inner(std::move(in)), picks(std::move(p)) {
    detail::require(!picks.empty(), "frames", "the subset of frames is empty");
  }
  std::vector<index> select(index length) const {
    // the inner selection before de-duplication, so positions mean what they meant for L = 64
    const auto all = raw(length);
    std::vector<index> out;
    for (auto p : picks) {
      if (p < 0 || p >= static_cast<index>(all.size()))
        throw usage_error("frames", "subset position " + std::to_string(p) + " is outside the " +
                                        std::to_string(all.size()) + " frames of " + inner.name());
      out.push_back(all[static_cast<std::size_t>(p)]);
    }
    return detail::ascending_unique(std::move(out));
  }
  std::string name() const {
    std::string n = "subset(" + inner.name() + ";";
    for (std::size_t i = 0; i < picks.size(); ++i) {
      if (i) n += ",";
      n += std::to_string(picks[i]);
    }
    return n + ")";
  }

 private:
  std::vector<index> raw(index length) const {
    if constexpr (std::is_same_v<Inner, uniform_frames>) {
      detail::check_length(length);
      return detail::linspace_indices(length, inner.count);
    } else {
      return inner.select(length);
    }
  }
};

/// PLARE's three frames: positions 0, 4, 7 of linspace(0, L-1, 8); t = 0, 36, 63 for L = 64.
inline subset_frames<uniform_frames> plare_frames() { return {uniform_frames(8), {0, 4, 7}}; }

static_assert(FrameSelector<uniform_frames> && FrameSelector<first_middle_last> &&
              FrameSelector<all_frames> && FrameSelector<given_frames> &&
              FrameSelector<subset_frames<uniform_frames>>);

PLARE_END_NAMESPACE
