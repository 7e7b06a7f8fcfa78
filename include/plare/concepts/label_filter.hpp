// SPDX-License-Identifier: MIT
/// @file concepts/label_filter.hpp
/// @brief The `LabelFilter` concept: what happens to "equal" labels in training.
#pragma once

#include <concepts>
#include <string>

#include "plare/core/label.hpp"

PLARE_BEGIN_NAMESPACE

struct label_filter_tag {};

namespace detail {
template <class F>
concept opts_into_label_filter = requires {
  typename F::label_filter_concept;
}
&&std::derived_from<typename F::label_filter_concept, label_filter_tag>;
template <class F>
concept filters_labels = requires(const F& f, label l) {
  { f.keep(l) } -> std::convertible_to<bool>;
  { f.weight(l) } -> std::convertible_to<double>;
  { f.target(l) } -> std::convertible_to<double>;
};
template <class F>
concept names_label_filter = requires(const F& f) {
  { f.name() } -> std::convertible_to<std::string>;
};
}  // namespace detail

/// A type F satisfies `LabelFilter` if:
/// 1. `F::label_filter_concept` names `plare::label_filter_tag`;
/// 2. `f.keep(l)`: whether the pair stays in the training set at all (dropped pairs serve
///    neither the preference loss nor the BC phase);
/// 3. `f.weight(l)`: the pair's weight in the preference loss; a weight-0 pair stays in the batch
///    and in its mean's denominator (PLARE's `ignore_unsure`, algorithm.md A.3);
/// 4. `f.target(l)`: the loss target y in [0, 1];
/// 5. `f.name()` names it.
/// @code
/// struct keep_all {
///   using label_filter_concept = plare::label_filter_tag;
///   bool keep(plare::label) const { return true; }
///   double weight(plare::label) const { return 1; }
///   double target(plare::label l) const { return l.y(); }
///   std::string name() const { return "keep-all"; }
/// };
/// @endcode
template <class F>
concept LabelFilter =
    detail::opts_into_label_filter<F> && detail::filters_labels<F> && detail::names_label_filter<F>;

/// Entry-point check: one sentence per missing requirement.
template <class F>
consteval bool check_label_filter() {
  static_assert(detail::opts_into_label_filter<F>,
                "plare: LabelFilter requirement failed: add `using label_filter_concept = "
                "plare::label_filter_tag;`");
  static_assert(detail::filters_labels<F>,
                "plare: LabelFilter requirement failed: add `bool keep(plare::label) const`, "
                "`double weight(plare::label) "
                "const` and `double target(plare::label) const`");
  static_assert(detail::names_label_filter<F>,
                "plare: LabelFilter requirement failed: add `std::string name() const`");
  return true;
}

PLARE_END_NAMESPACE
