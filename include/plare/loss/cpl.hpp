// SPDX-License-Identifier: MIT
/// @file loss/cpl.hpp
/// @brief Contrastive Preference Learning's loss exactly as CPL computes it (algorithm.md A.2-A.4):
///        `cpl_loss` (pairs, biased logistic loss, soft labels, weights) and `cpl_score_loss`
///        (the dense score variant: all pairs of a batch ranked by a score).
///
/// The per-pair arithmetic (B pairs, not B*L steps) runs in double for both scalar types: it is
/// negligible next to the network and it keeps the float loss equal to the double one to float
/// precision even when segment scores reach 1e4.
#pragma once

#include <algorithm>
#include <cmath>
#include <numeric>
#include <span>
#include <string>
#include <vector>

#include "plare/concepts/loss.hpp"
#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
/// log(1 + e^x) without overflow for large x or loss of precision for very negative x.
inline double softplus(double x) noexcept {
  return x > 0 ? x + std::log1p(std::exp(-x)) : std::log1p(std::exp(x));
}
/// 1 / (1 + e^-x), evaluated on the side where the exponential cannot overflow.
inline double sigmoid(double x) noexcept {
  if (x >= 0) return 1.0 / (1.0 + std::exp(-x));
  const double z = std::exp(x);
  return z / (1.0 + z);
}
inline void require_finite_positive(double v, const char* option) {
  require(std::isfinite(v) && v > 0, option,
          "must be positive and finite, got " + std::to_string(v));
}
}  // namespace detail

/// |logit| above which a pair's logistic loss counts as saturated: ln 99 = 4.595. There the
/// slope sigmoid(-u) of softplus(-u) is within 1% of its asymptote, and the model's preference
/// probability sigmoid(u) is beyond 99:1 either way. For u < -4.6 the loss is linear in the
/// scores (each update pushes the preferred segment up and the other down by a fixed amount,
/// however clearly the pair is preferred); for u > 4.6 the pair gives almost no gradient.
inline constexpr double cpl_saturation_logit = 4.59511985013458992685;  // ln 99

/// Cheap per-batch diagnostics of the CPL loss (reductions over values the loss computes anyway).
struct cpl_batch_stats {
  double accuracy = 0;    ///< CPL's logged preference accuracy (see `cpl_loss::accuracy`)
  double score_mean = 0;  ///< mean segment score A over the 2B segments
  double score_std = 0;   ///< their standard deviation (population)
  /// Mean over the weighted pairs of the biased logit of the target: A+ - lambda A- for a hard
  /// label; a soft label y mixes the two as the loss does: y (A2 - lambda A1) + (1 - y) (A1 -
  /// lambda A2).
  double logit_mean = 0;
  /// Share of the weighted pairs whose |logit| exceeds `cpl_saturation_logit` (soft labels
  /// count each side with its weight in the loss).
  double saturated = 0;
};

/// Settings of the CPL losses.
struct cpl_options {
  /// Temperature alpha: a segment's score is alpha * sum_t gamma^t log pi(a_t|s_t).
  double alpha = 0.1;
  /// Contrastive bias lambda in (0, 1]: the non-preferred score enters as lambda * A. lambda < 1
  /// favours in-distribution solutions (CPL issue #12); CPL and PLARE use 0.5.
  double contrastive_bias = 0.5;
  /// Per-step discount gamma in (0, 1]. CPL's code uses none (gamma = 1, the default); the
  /// paper's equation writes gamma^t.
  double discount = 1.0;

  /// @throws usage_error naming `alpha`, `bias` (lambda) or `discount`.
  void validate() const {
    detail::require_finite_positive(alpha, "alpha");
    if (!(contrastive_bias > 0 && contrastive_bias <= 1)) [[unlikely]]
      throw usage_error("bias", "the contrastive bias lambda must lie in (0, 1], got " +
                                    std::to_string(contrastive_bias));
    if (!(discount > 0 && discount <= 1)) [[unlikely]]
      throw usage_error("discount", "must lie in (0, 1], got " + std::to_string(discount));
  }
};

namespace detail {
/// A(sigma_k) = alpha * sum_t gamma^t logp(t, k) for each column k of the L x K `logp`.
template <Real S>
void segment_scores(const cpl_options& o, const const_matrix_ref<S>& logp,
                    std::vector<double>& out) {
  out.assign(static_cast<std::size_t>(logp.cols()), 0.0);
  for (index k = 0; k < logp.cols(); ++k) {
    double s = 0, d = 1;
    for (index t = 0; t < logp.rows(); ++t) {
      s += d * static_cast<double>(logp(t, k));
      d *= o.discount;
    }
    out[static_cast<std::size_t>(k)] = o.alpha * s;
  }
}
/// d_logp(t, k) = dA_k * alpha * gamma^t.
template <Real S>
void scatter_score_gradient(const cpl_options& o, const std::vector<double>& d_score,
                            matrix_ref<S>& d_logp) {
  for (index k = 0; k < d_logp.cols(); ++k) {
    double d = o.alpha * d_score[static_cast<std::size_t>(k)];
    for (index t = 0; t < d_logp.rows(); ++t) {
      d_logp(t, k) = static_cast<S>(d);
      d *= o.discount;
    }
  }
}
template <Real S>
void check_pair_batch(const const_matrix_ref<S>& logp, std::size_t ny, std::size_t nw) {
  if (logp.cols() % 2 != 0 || logp.cols() == 0) [[unlikely]]
    throw usage_error("logp", "needs 2B columns (B first segments, then B second segments), got " +
                                  std::to_string(logp.cols()));
  const auto b = static_cast<std::size_t>(logp.cols() / 2);
  if (ny != b) [[unlikely]]
    throw usage_error("labels",
                      "has " + std::to_string(ny) + " targets for " + std::to_string(b) + " pairs");
  if (nw != b) [[unlikely]]
    throw usage_error("weights",
                      "has " + std::to_string(nw) + " weights for " + std::to_string(b) + " pairs");
}
}  // namespace detail

/// CPL's pairwise loss (`biased_bce_with_logits`); models `PreferenceLoss`.
///
/// For pair k with scores A1 (column k) and A2 (column B + k), target y (1: second preferred):
///   l_k = y * softplus(-(A2 - lambda A1)) + (1 - y) * softplus(-(A1 - lambda A2)),
/// and the loss is (1/B) sum_k w_k l_k: weight-0 pairs (PLARE's `ignore_unsure`) stay in the
/// denominator. y = 0.5 is CPL's soft 50/50 label. No logit clipping, no label smoothing.
/// The object keeps per-pair scratch between calls (no allocation per step), so one instance
/// must not be used from two threads at once; copies are independent.
class cpl_loss {
 public:
  using preference_loss_concept = preference_loss_tag;

  /// @throws usage_error for a bad option.
  explicit cpl_loss(cpl_options o = {}) : o_(o) { o_.validate(); }
  const cpl_options& options() const noexcept { return o_; }

  float value_and_gradient(const_matrix_ref<float> logp, std::span<const float> y,
                           std::span<const float> w, matrix_ref<float> d_logp) const {
    return static_cast<float>(impl(logp, y, w, &d_logp));
  }
  double value_and_gradient(const_matrix_ref<double> logp, std::span<const double> y,
                            std::span<const double> w, matrix_ref<double> d_logp) const {
    return impl(logp, y, w, &d_logp);
  }
  double value(const_matrix_ref<float> logp, std::span<const float> y,
               std::span<const float> w) const {
    return impl<float>(logp, y, w, nullptr);
  }
  double value(const_matrix_ref<double> logp, std::span<const double> y,
               std::span<const double> w) const {
    return impl<double>(logp, y, w, nullptr);
  }

  /// CPL's logged preference accuracy: mean_k [ [A2 > A1] == round(y_k) ], with the unbiased
  /// comparison (lambda not applied) and torch's round-half-to-even, so y = 0.5 counts as
  /// "first preferred". Weights are ignored, as in CPL.
  double accuracy(const_matrix_ref<float> logp, std::span<const float> y) const {
    return acc(logp, y);
  }
  double accuracy(const_matrix_ref<double> logp, std::span<const double> y) const {
    return acc(logp, y);
  }

  /// CPL's accuracy and the loss's regime on one batch: score mean and spread, mean biased
  /// logit and the saturated share (weights as in the loss: weight-0 pairs are left out of the
  /// logit statistics). One pass over the scores; no allocation once shapes are stable.
  cpl_batch_stats batch_stats(const_matrix_ref<float> logp, std::span<const float> y,
                              std::span<const float> w) const {
    return stats(logp, y, w);
  }
  cpl_batch_stats batch_stats(const_matrix_ref<double> logp, std::span<const double> y,
                              std::span<const double> w) const {
    return stats(logp, y, w);
  }

 private:
  template <Real S>
  double impl(const const_matrix_ref<S>& logp, std::span<const S> y, std::span<const S> w,
              matrix_ref<S>* d_logp) const {
    detail::check_pair_batch(logp, y.size(), w.size());
    if (d_logp)
      if (!(d_logp->rows() == logp.rows() && d_logp->cols() == logp.cols())) [[unlikely]]
        throw usage_error("d_logp", "must have the shape of logp");
    const index b = logp.cols() / 2;
    detail::segment_scores(o_, logp, scores_);
    d_scores_.assign(scores_.size(), 0.0);
    const double lam = o_.contrastive_bias;
    double total = 0;
    for (index k = 0; k < b; ++k) {
      const auto i1 = static_cast<std::size_t>(k), i2 = static_cast<std::size_t>(b + k);
      const double a1 = scores_[i1], a2 = scores_[i2];
      const double yk = static_cast<double>(y[i1]), wk = static_cast<double>(w[i1]);
      const double u1 = a2 - lam * a1;  // logit of "second preferred"
      const double u2 = a1 - lam * a2;  // logit of "first preferred"
      total += wk * (yk * detail::softplus(-u1) + (1 - yk) * detail::softplus(-u2));
      // d softplus(-u)/du = -sigmoid(-u)
      const double s1 = detail::sigmoid(-u1), s2 = detail::sigmoid(-u2);
      const double scale = wk / static_cast<double>(b);
      d_scores_[i2] = scale * (-yk * s1 + (1 - yk) * lam * s2);
      d_scores_[i1] = scale * (yk * lam * s1 - (1 - yk) * s2);
    }
    if (d_logp) detail::scatter_score_gradient(o_, d_scores_, *d_logp);
    return total / static_cast<double>(b);
  }
  template <Real S>
  double acc(const const_matrix_ref<S>& logp, std::span<const S> y) const {
    detail::check_pair_batch(logp, y.size(), y.size());
    const index b = logp.cols() / 2;
    detail::segment_scores(o_, logp, scores_);
    index hits = 0;
    for (index k = 0; k < b; ++k) {
      const bool second_better =
          scores_[static_cast<std::size_t>(b + k)] > scores_[static_cast<std::size_t>(k)];
      // round half to even on [0, 1]: only y > 0.5 rounds to 1
      const bool target_second = static_cast<double>(y[static_cast<std::size_t>(k)]) > 0.5;
      hits += second_better == target_second ? 1 : 0;
    }
    return static_cast<double>(hits) / static_cast<double>(b);
  }

  template <Real S>
  cpl_batch_stats stats(const const_matrix_ref<S>& logp, std::span<const S> y,
                        std::span<const S> w) const {
    detail::check_pair_batch(logp, y.size(), w.size());
    const index b = logp.cols() / 2;
    detail::segment_scores(o_, logp, scores_);
    cpl_batch_stats st;
    double sum = 0, sum2 = 0;
    for (double a : scores_) sum += a;
    const double n = static_cast<double>(scores_.size());
    st.score_mean = sum / n;
    for (double a : scores_) sum2 += (a - st.score_mean) * (a - st.score_mean);
    st.score_std = std::sqrt(sum2 / n);
    const double lam = o_.contrastive_bias, sat = cpl_saturation_logit;
    double wsum = 0, logit = 0, saturated = 0;
    index hits = 0;
    for (index k = 0; k < b; ++k) {
      const auto i1 = static_cast<std::size_t>(k), i2 = static_cast<std::size_t>(b + k);
      const double a1 = scores_[i1], a2 = scores_[i2];
      const double yk = static_cast<double>(y[i1]), wk = static_cast<double>(w[i1]);
      hits += (a2 > a1) == (yk > 0.5) ? 1 : 0;
      const double u1 = a2 - lam * a1, u2 = a1 - lam * a2;  // "second preferred", "first preferred"
      wsum += wk;
      logit += wk * (yk * u1 + (1 - yk) * u2);
      saturated += wk * (yk * (std::abs(u1) > sat ? 1.0 : 0.0) +
                         (1 - yk) * (std::abs(u2) > sat ? 1.0 : 0.0));
    }
    st.accuracy = static_cast<double>(hits) / static_cast<double>(b);
    if (wsum > 0) {
      st.logit_mean = logit / wsum;
      st.saturated = saturated / wsum;
    }
    return st;
  }

  cpl_options o_;
  // per-pair scratch, reused across calls (sized B or 2B: no allocation once shapes are stable)
  mutable std::vector<double> scores_, d_scores_;
};

static_assert(PreferenceLoss<cpl_loss, float>);
static_assert(PreferenceLoss<cpl_loss, double>);

/// CPL's dense score variant (`biased_bce_with_scores`, algorithm.md A.4): one batch of B
/// segments (logp is L x B), each with a scalar teacher score. Segments are sorted ascending by
/// score (stable, so ties keep batch order); every pair i < j of the sorted order counts with j
/// preferred: loss = mean over the B(B-1)/2 pairs of softplus(-(A_j - lambda A_i)).
class cpl_score_loss {
 public:
  explicit cpl_score_loss(cpl_options o = {}) : o_(o) { o_.validate(); }
  const cpl_options& options() const noexcept { return o_; }

  float value_and_gradient(const_matrix_ref<float> logp, std::span<const double> scores,
                           matrix_ref<float> d_logp) const {
    return static_cast<float>(impl(logp, scores, &d_logp));
  }
  double value_and_gradient(const_matrix_ref<double> logp, std::span<const double> scores,
                            matrix_ref<double> d_logp) const {
    return impl(logp, scores, &d_logp);
  }
  double value(const_matrix_ref<double> logp, std::span<const double> scores) const {
    return impl<double>(logp, scores, nullptr);
  }

 private:
  template <Real S>
  double impl(const const_matrix_ref<S>& logp, std::span<const double> scores,
              matrix_ref<S>* d_logp) const {
    const index b = logp.cols();
    if (!(b >= 2)) [[unlikely]]
      throw usage_error("logp",
                        "the score variant needs at least 2 segments, got " + std::to_string(b));
    if (!(static_cast<index>(scores.size()) == b)) [[unlikely]]
      throw usage_error("scores", "has " + std::to_string(scores.size()) + " scores for " +
                                      std::to_string(b) + " segments");
    if (d_logp)
      if (!(d_logp->rows() == logp.rows() && d_logp->cols() == logp.cols())) [[unlikely]]
        throw usage_error("d_logp", "must have the shape of logp");
    detail::segment_scores(o_, logp, a_);
    order_.resize(static_cast<std::size_t>(b));
    std::iota(order_.begin(), order_.end(), index{0});
    std::stable_sort(order_.begin(), order_.end(), [&](index p, index q) {
      return scores[static_cast<std::size_t>(p)] < scores[static_cast<std::size_t>(q)];
    });
    d_a_.assign(static_cast<std::size_t>(b), 0.0);
    const double lam = o_.contrastive_bias;
    const double npairs = static_cast<double>(b) * static_cast<double>(b - 1) / 2.0;
    double total = 0;
    for (index i = 0; i < b; ++i)
      for (index j = i + 1; j < b; ++j) {
        const auto si = static_cast<std::size_t>(order_[static_cast<std::size_t>(i)]);
        const auto sj = static_cast<std::size_t>(order_[static_cast<std::size_t>(j)]);
        const double u = a_[sj] - lam * a_[si];
        total += detail::softplus(-u);
        const double s = detail::sigmoid(-u) / npairs;
        d_a_[sj] -= s;
        d_a_[si] += lam * s;
      }
    if (d_logp) detail::scatter_score_gradient(o_, d_a_, *d_logp);
    return total / npairs;
  }

  cpl_options o_;
  mutable std::vector<double> a_, d_a_;
  mutable std::vector<index> order_;
};

PLARE_END_NAMESPACE
