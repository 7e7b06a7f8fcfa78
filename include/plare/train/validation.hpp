// SPDX-License-Identifier: MIT
/// @file train/validation.hpp
/// @brief Held-out preference labels: a seeded split of a preference dataset that never puts
///        the same pair on both sides, and the preference accuracy of a policy on labelled
///        pairs (issue 25: do the learned preferences generalise?).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "plare/core/error.hpp"
#include "plare/core/preference.hpp"
#include "plare/core/rng.hpp"
#include "plare/filter/label_filters.hpp"
#include "plare/loss/cpl.hpp"
#include "plare/loss/likelihood.hpp"
#include "plare/nn/mlp_policy.hpp"
#include "plare/train/batch.hpp"

PLARE_BEGIN_NAMESPACE

/// A preference dataset cut into the records trained on and the held-out ones.
struct preference_split {
  preference_dataset train;       ///< the records not held out, in their original order
  preference_dataset validation;  ///< the held-out records, in their original order
};

namespace detail {
/// A pair's segments as an unordered key: (a, b) and (b, a) are the same comparison.
inline std::tuple<index, index, index, index, index, index> pair_key(const pair_ref& p) {
  auto a = std::tuple(p.first.episode, p.first.start, p.first.length);
  auto b = std::tuple(p.second.episode, p.second.start, p.second.length);
  if (b < a) std::swap(a, b);
  return std::tuple_cat(a, b);
}
}  // namespace detail

/// Holds out about `fraction` of the records of `prefs` (round(fraction * N), at least one when
/// fraction > 0 and N > 1), chosen by `seed`: the same seed gives the same split. Records of the
/// same comparison (the same two segments, in either order) always land on the same side, so no
/// held-out pair is also trained on. `fraction` = 0 keeps every record for training, unchanged.
/// @throws usage_error `val_fraction` unless 0 <= fraction < 1.
inline preference_split split_preferences(const preference_dataset& prefs, double fraction,
                                          std::uint64_t seed) {
  detail::require(std::isfinite(fraction) && fraction >= 0 && fraction < 1, "val_fraction",
                  [&] { return "must lie in [0, 1), got " + std::to_string(fraction); });
  preference_split out;
  out.train.source_dataset = out.validation.source_dataset = prefs.source_dataset;
  out.train.settings_json = out.validation.settings_json = prefs.settings_json;
  const auto n = prefs.records.size();
  auto want = static_cast<std::size_t>(std::llround(fraction * static_cast<double>(n)));
  if (fraction > 0 && want == 0 && n > 1) want = 1;
  if (want == 0) {
    out.train.records = prefs.records;
    return out;
  }
  // group the records by comparison, then take whole groups in a seeded random order
  std::vector<std::size_t> order(n);
  for (std::size_t i = 0; i < n; ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return detail::pair_key(prefs.records[a].pair) < detail::pair_key(prefs.records[b].pair);
  });
  std::vector<std::size_t> group_begin;  // into `order`
  for (std::size_t i = 0; i < n; ++i)
    if (i == 0 || detail::pair_key(prefs.records[order[i]].pair) !=
                      detail::pair_key(prefs.records[order[i - 1]].pair))
      group_begin.push_back(i);
  group_begin.push_back(n);
  const std::size_t groups = group_begin.size() - 1;
  std::vector<std::size_t> perm(groups);
  for (std::size_t g = 0; g < groups; ++g) perm[g] = g;
  rng g = rng::stream(seed ^ 0x3C6EF372FE94F82Bull, 0);
  for (std::size_t i = groups; i > 1; --i)
    std::swap(perm[i - 1], perm[uniform_index(g, i)]);  // Fisher-Yates
  std::vector<char> held(n, 0);
  std::size_t taken = 0;
  for (std::size_t k = 0; k < groups && taken < want; ++k)
    for (std::size_t i = group_begin[perm[k]]; i < group_begin[perm[k] + 1]; ++i, ++taken)
      held[order[i]] = 1;
  if (taken == n) [[unlikely]]
    throw usage_error("val_fraction", "holds out all " + std::to_string(n) +
                                          " labels (they are copies of one pair); "
                                          "lower it or use 0");
  for (std::size_t i = 0; i < n; ++i)
    (held[i] ? out.validation : out.train).records.push_back(prefs.records[i]);
  return out;
}

/// A policy's preferences on labelled pairs.
struct preference_metrics {
  index pairs = 0;        ///< strict pairs scored (equal labels have no right answer: left out)
  double accuracy = 0;    ///< share with [A2 > A1] == [second preferred]
  double loss = 0;        ///< mean CPL loss of the pairs (hard labels, weight 1)
  double logit_mean = 0;  ///< mean biased logit A+ - lambda A-
  double saturated = 0;   ///< share with |logit| > cpl_saturation_logit
};

/// Scores labelled pairs with a policy in evaluation mode (dropout off, deterministic), in
/// chunks of the pairs' batch layout with CPL's action clipping, exactly as training gathers
/// them. Keep one per pair set: it holds the gather buffers (and a clipped copy of the actions).
template <Real S>
class preference_evaluator {
 public:
  /// `pairs`: the strict ones are kept (y = 0 or 1); `chunk` pairs are scored per pass.
  /// The dataset must outlive the evaluator.
  preference_evaluator(const trajectory_dataset<S>& ds, const std::vector<training_pair>& pairs,
                       index chunk = 64) {
    for (const auto& p : pairs)
      if (p.y == 0.0 || p.y == 1.0) pairs_.push_back(p);
    if (pairs_.empty()) return;
    chunk_ = std::min<index>(chunk, static_cast<index>(pairs_.size()));
    batch_ = std::make_unique<pair_batch<S>>(ds, pairs_, chunk_);
    idx_.resize(static_cast<std::size_t>(chunk_));
    logp_.resize(batch_->segment_length(), 2 * chunk_);
    mu_.resize(ds.action_dim(), 2 * chunk_ * batch_->segment_length());
  }
  // the gatherer keeps a pointer to `pairs_`
  preference_evaluator(const preference_evaluator&) = delete;
  preference_evaluator& operator=(const preference_evaluator&) = delete;

  index size() const noexcept { return static_cast<index>(pairs_.size()); }

  preference_metrics operator()(const mlp_policy<S>& policy, const cpl_options& o) {
    preference_metrics m;
    m.pairs = size();
    if (m.pairs == 0) return m;
    const index n = size();
    index hits = 0;
    double loss = 0, logit = 0, saturated = 0;
    for (index first = 0; first < n; first += chunk_) {
      const index real = std::min(chunk_, n - first);
      for (index k = 0; k < chunk_; ++k) idx_[static_cast<std::size_t>(k)] = (first + k) % n;
      batch_->gather(idx_);
      policy.act(batch_->obs, mu_);
      squared_error_log_likelihood<S>(mu_, batch_->act, diff_, logp_);
      detail::segment_scores(o, const_matrix_ref<S>(logp_), scores_);
      for (index k = 0; k < real; ++k) {
        const double a1 = scores_[static_cast<std::size_t>(k)],
                     a2 = scores_[static_cast<std::size_t>(chunk_ + k)];
        const bool second = pairs_[static_cast<std::size_t>(first + k)].y > 0.5;
        hits += (a2 > a1) == second ? 1 : 0;
        const double u = second ? a2 - o.contrastive_bias * a1 : a1 - o.contrastive_bias * a2;
        loss += detail::softplus(-u);
        logit += u;
        saturated += std::abs(u) > cpl_saturation_logit ? 1.0 : 0.0;
      }
    }
    const double dn = static_cast<double>(n);
    m.accuracy = static_cast<double>(hits) / dn;
    m.loss = loss / dn;
    m.logit_mean = logit / dn;
    m.saturated = saturated / dn;
    return m;
  }

 private:
  std::vector<training_pair> pairs_;
  index chunk_ = 0;
  std::unique_ptr<pair_batch<S>> batch_;
  std::vector<index> idx_;
  matrix<S> logp_, mu_, diff_;
  std::vector<double> scores_;
};

PLARE_END_NAMESPACE
