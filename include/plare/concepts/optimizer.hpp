// SPDX-License-Identifier: MIT
/// @file concepts/optimizer.hpp
/// @brief The `Optimizer` concept: updates a flat parameter vector from its gradient.
#pragma once

#include <concepts>
#include <span>

#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct optimizer_tag {};

template <class O>
concept opts_into_optimizer = requires { typename O::optimizer_concept; } &&
                              std::derived_from<typename O::optimizer_concept, optimizer_tag>;

/// A type O satisfies `Optimizer<O, S>` if:
/// 1. `O::optimizer_concept` names `plare::optimizer_tag`;
/// 2. `o.step(params, grad)` updates `params` in place from `grad` (same size), allocating
///    nothing after the first call;
/// 3. `o.reset()` forgets its state (moments, step count): CPL recreates Adam after BC;
/// 4. `o.set_learning_rate(lr)` sets the rate of the next step (schedules live outside).
template <class O, class S>
concept Optimizer = Real<S> && opts_into_optimizer<O> &&
                    requires(O& o, std::span<S> params, std::span<const S> grad, double lr) {
                      { o.step(params, grad) };
                      { o.reset() };
                      { o.set_learning_rate(lr) };
                    };

PLARE_END_NAMESPACE
