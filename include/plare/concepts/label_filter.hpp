// SPDX-License-Identifier: MIT
/// @file concepts/label_filter.hpp
/// @brief The `LabelFilter` concept: what happens to "equal" labels in training.
#pragma once

#include <concepts>
#include <string>

#include "plare/core/label.hpp"

PLARE_BEGIN_NAMESPACE

struct label_filter_tag {};

template <class F>
concept opts_into_label_filter = requires { typename F::label_filter_concept; } &&
                                 std::derived_from<typename F::label_filter_concept, label_filter_tag>;
template <class F>
concept filters_labels = requires(const F& f, label l) {
  { f.keep(l) } -> std::convertible_to<bool>;
  { f.weight(l) } -> std::convertible_to<double>;
  { f.target(l) } -> std::convertible_to<double>;
};

/// A type F satisfies `LabelFilter` if:
/// 1. `F::label_filter_concept` names `plare::label_filter_tag`;
/// 2. `f.keep(l)`: whether the pair stays in the training set at all (dropped pairs serve
///    neither the preference loss nor the BC phase);
/// 3. `f.weight(l)`: the pair's weight in the preference loss; a weight-0 pair stays in the batch
///    and in its mean's denominator (PLARE's `ignore_unsure`, algorithm.md A.3);
/// 4. `f.target(l)`: the loss target y in [0, 1];
/// 5. `f.name()` names it.
template <class F>
concept LabelFilter = opts_into_label_filter<F> && filters_labels<F> && requires(const F& f) {
  { f.name() } -> std::convertible_to<std::string>;
};

PLARE_END_NAMESPACE
