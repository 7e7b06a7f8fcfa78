// SPDX-License-Identifier: MIT
/// @file filter/label_filters.hpp
/// @brief What training does with "equal" labels: PLARE's `ignore_equal`, `drop_equal` and
///        CPL's `soft_equal`; and the training pairs a filter makes of a preference dataset.
///
/// - `ignore_equal` (PLARE's `ignore_unsure`): equal pairs stay in the batch with weight 0;
///   the batch mean keeps its full denominator B (algorithm.md A.3), and the pairs still serve
///   the BC phase.
/// - `drop_equal`: equal pairs are removed from the dataset (RL-VLM-F's choice).
/// - `soft_equal` (CPL without ignore_unsure): y = 0.5, weight 1.
#pragma once

#include <string>
#include <vector>

#include "plare/concepts/label_filter.hpp"
#include "plare/core/preference.hpp"

PLARE_BEGIN_NAMESPACE

struct ignore_equal {
  using label_filter_concept = label_filter_tag;
  bool keep(label) const noexcept { return true; }
  double weight(label l) const noexcept { return l.is_equal() ? 0.0 : 1.0; }
  double target(label l) const noexcept { return l.y(); }
  std::string name() const { return "ignore-equal"; }
};

struct drop_equal {
  using label_filter_concept = label_filter_tag;
  bool keep(label l) const noexcept { return !l.is_equal(); }
  double weight(label) const noexcept { return 1.0; }
  double target(label l) const noexcept { return l.y(); }
  std::string name() const { return "drop-equal"; }
};

struct soft_equal {
  using label_filter_concept = label_filter_tag;
  bool keep(label) const noexcept { return true; }
  double weight(label) const noexcept { return 1.0; }
  double target(label l) const noexcept { return l.y(); }
  std::string name() const { return "soft-equal"; }
};

static_assert(LabelFilter<ignore_equal> && LabelFilter<drop_equal> && LabelFilter<soft_equal>);

/// A pair as training sees it: the segments, the loss target y and the loss weight.
struct training_pair {
  pair_ref pair;
  double y = 0.5;
  double weight = 1.0;
};

/// The pairs of `prefs` that `filter` keeps, with its targets and weights, in dataset order.
template <class F>
std::vector<training_pair> make_training_pairs(const preference_dataset& prefs, const F& filter) {
  static_assert(check_label_filter<F>());
  std::vector<training_pair> out;
  if constexpr (LabelFilter<F>) {  // else the check above has said what is missing
    out.reserve(prefs.records.size());
    for (const auto& r : prefs.records)
      if (filter.keep(r.value))
        out.push_back({r.pair, filter.target(r.value), filter.weight(r.value)});
  }
  return out;
}

PLARE_END_NAMESPACE
