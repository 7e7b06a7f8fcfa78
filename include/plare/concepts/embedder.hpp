// SPDX-License-Identifier: MIT
/// @file concepts/embedder.hpp
/// @brief The `Embedder` concept: images (one frame, or a clip of frames) and text to vectors
///        in one space, for the similarity-reward baselines (IQL-CLIP / VLM-RMs: a frame;
///        IQL-RoboCLIP: a clip), issue 19.
#pragma once

#include <concepts>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plare/core/image.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct embedder_tag {};

namespace detail {
template <class E>
concept opts_into_embedder = requires {
  typename E::embedder_concept;
}
&&std::derived_from<typename E::embedder_concept, embedder_tag>;
template <class E>
concept embeds = requires(const E& e, std::span<const rgb_image> clip, std::string_view text) {
  { e.embed_frames(clip) } -> std::same_as<std::vector<float>>;
  { e.embed_text(text) } -> std::same_as<std::vector<float>>;
  { e.dimension() } -> std::convertible_to<index>;
  { e.name() } -> std::convertible_to<std::string>;
};
}  // namespace detail

/// A type E satisfies `Embedder` if:
/// 1. `E::embedder_concept` names `plare::embedder_tag`;
/// 2. `e.embed_frames(clip)` maps one frame (a CLIP-style image encoder) or several consecutive
///    frames (a video encoder, RoboCLIP's S3D) to a vector of `e.dimension()` entries;
/// 3. `e.embed_text(text)` maps a task description to a vector in the same space;
/// 4. `e.name()` describes it (recorded with the rewards).
/// Both are deterministic: the same input gives the same vector.
template <class E>
concept Embedder = detail::opts_into_embedder<E> && detail::embeds<E>;

template <class E>
consteval bool check_embedder() {
  static_assert(
      detail::opts_into_embedder<E>,
      "plare: Embedder requirement failed: add `using embedder_concept = plare::embedder_tag;`");
  static_assert(detail::embeds<E>,
                "plare: Embedder requirement failed: add `std::vector<float> "
                "embed_frames(std::span<const plare::rgb_image>) "
                "const`, `std::vector<float> embed_text(std::string_view) const`, `index "
                "dimension() const` and "
                "`std::string name() const`");
  return true;
}

PLARE_END_NAMESPACE
