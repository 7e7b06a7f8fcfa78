// SPDX-License-Identifier: MIT
/// @file concepts/environment.hpp
/// @brief The `Environment` concept and its refinements `RenderableEnvironment` and
///        `StatefulEnvironment`.
#pragma once

#include <concepts>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plare/core/image.hpp"
#include "plare/core/rng.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct environment_tag {};

/// What one environment step reports.
struct step_result {
  double reward = 0;
  bool success = false;  ///< the task's success rule holds after this step
  bool done = false;     ///< the episode ended (horizon reached or terminal)
};

namespace detail {
template <class E>
concept opts_into_environment = requires {
  typename E::environment_concept;
}
&&std::derived_from<typename E::environment_concept, environment_tag>;
template <class E>
concept has_environment_dims = requires(const E& e) {
  { e.observation_dim() } -> std::convertible_to<index>;
  { e.action_dim() } -> std::convertible_to<index>;
  { e.max_episode_steps() } -> std::convertible_to<index>;
};
template <class E>
concept steps = requires(E& e, const E& ce, rng& g, const_vector_ref<double> a) {
  { e.reset(g) } -> std::convertible_to<const vector<double>&>;
  { e.step(a) } -> std::same_as<step_result>;
  { ce.observation() } -> std::convertible_to<const vector<double>&>;
};
}  // namespace detail

/// A type E satisfies `Environment` if:
/// 1. `E::environment_concept` names `plare::environment_tag`;
/// 2. `e.observation_dim()`, `e.action_dim()`, `e.max_episode_steps()` give D, A and the horizon;
/// 3. `e.reset(g)` starts an episode, randomised from the explicit `g`, and returns the first
///    observation; `e.observation()` returns the current one (length D, double);
/// 4. `e.step(a)` applies an action of length A (components in [-1, 1]) and returns reward,
///    success and done (done after max_episode_steps() steps at the latest).
/// @see RenderableEnvironment, StatefulEnvironment
template <class E>
concept Environment =
    detail::opts_into_environment<E> && detail::has_environment_dims<E> && detail::steps<E>;

/// An `Environment` that renders its current state: `e.render(width, height)` -> `rgb_image`
/// from its default view, `e.render(width, height, camera)` from the camera named `camera`
/// (a `std::string_view`; empty means the default view; an unknown name throws `usage_error`
/// naming the known ones), and `e.cameras()` lists the names.
template <class E>
concept RenderableEnvironment = Environment<E> &&
    requires(E& e, const E& ce, int w, int h, std::string_view camera) {
  { e.render(w, h) } -> std::same_as<rgb_image>;
  { e.render(w, h, camera) } -> std::same_as<rgb_image>;
  { ce.cameras() } -> std::convertible_to<std::vector<std::string>>;
};

/// An `Environment` whose full state can be saved and restored for exact replay:
/// `e.save_state()` -> `std::vector<double>` of `e.state_dim()` values, `e.restore_state(s)`.
template <class E>
concept StatefulEnvironment = Environment<E> &&
    requires(E& e, const E& ce, std::span<const double> s) {
  { ce.state_dim() } -> std::convertible_to<index>;
  { ce.save_state() } -> std::same_as<std::vector<double>>;
  {e.restore_state(s)};
};

template <class E>
consteval bool check_environment() {
  static_assert(detail::opts_into_environment<E>,
                "plare: Environment requirement failed: add `using environment_concept = "
                "plare::environment_tag;`");
  static_assert(
      detail::has_environment_dims<E>,
      "plare: Environment requirement failed: add `observation_dim()`, `action_dim()` and "
      "`max_episode_steps()`");
  static_assert(
      detail::steps<E>,
      "plare: Environment requirement failed: add `reset(plare::rng&)`, `observation()` and "
      "`plare::step_result step(plare::const_vector_ref<double>)`");
  return true;
}

PLARE_END_NAMESPACE
