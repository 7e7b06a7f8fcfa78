// SPDX-License-Identifier: MIT
/// @file concepts/frame_selector.hpp
/// @brief The `FrameSelector` concept: which steps of a segment a VLM is shown.
#pragma once

#include <concepts>
#include <string>
#include <vector>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct frame_selector_tag {};

namespace detail {
template <class F>
concept opts_into_frame_selector = requires {
  typename F::frame_selector_concept;
}
&&std::derived_from<typename F::frame_selector_concept, frame_selector_tag>;
template <class F>
concept selects_frames = requires(const F& f, index length) {
  { f.select(length) } -> std::same_as<std::vector<index>>;
};
template <class F>
concept names_frame_selector = requires(const F& f) {
  { f.name() } -> std::convertible_to<std::string>;
};
}  // namespace detail

/// A type F satisfies `FrameSelector` if:
/// 1. `F::frame_selector_concept` names `plare::frame_selector_tag`;
/// 2. `f.select(L)` returns the step indices to show, each in [0, L), ascending, deterministic
///    given the selector's configuration (the same frames on every run, so labels are
///    reproducible and resumable);
/// 3. `f.name()` describes it (stored with the labels).
template <class F>
concept FrameSelector = detail::opts_into_frame_selector<F> && detail::selects_frames<F> &&
    detail::names_frame_selector<F>;

template <class F>
consteval bool check_frame_selector() {
  static_assert(detail::opts_into_frame_selector<F>,
                "plare: FrameSelector requirement failed: add `using frame_selector_concept = "
                "plare::frame_selector_tag;`");
  static_assert(detail::selects_frames<F>,
                "plare: FrameSelector requirement failed: add `std::vector<plare::index> "
                "select(plare::index length) const`");
  static_assert(detail::names_frame_selector<F>,
                "plare: FrameSelector requirement failed: add `std::string name() const`");
  return true;
}

PLARE_END_NAMESPACE
