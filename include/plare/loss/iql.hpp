// SPDX-License-Identifier: MIT
/// @file loss/iql.hpp
/// @brief The losses of the paper's baselines (issue 19, algorithm.md B.3 and E): the
///        Bradley-Terry loss of a reward model on segment reward sums, and IQL's three losses:
///        expectile value regression, the Q functions' squared TD error and advantage-weighted
///        policy extraction (AWR).
///
/// Each function takes a batch's values, writes the gradient of its loss with respect to them
/// into a buffer the caller owns (resized only when the shape changes, so a training step with
/// stable shapes allocates nothing) and returns the loss. Sums and means are taken in double.
#pragma once

#include <algorithm>
#include <cmath>
#include <span>
#include <string>

#include "plare/core/error.hpp"
#include "plare/core/types.hpp"
#include "plare/loss/cpl.hpp"  // detail::softplus, detail::sigmoid

PLARE_BEGIN_NAMESPACE

namespace detail {
inline void require_batch(std::size_t have, std::size_t want, const char* what) {
  if (!(have == want)) [[unlikely]]
    throw usage_error(
        what, "has " + std::to_string(have) + " entries for a batch of " + std::to_string(want));
}
}  // namespace detail

/// What the Bradley-Terry loss saw on a batch.
struct bradley_terry_result {
  double loss = 0;
  double accuracy = 0;  ///< share of the pairs with y != 0.5 whose larger sum is the preferred one
  index decided = 0;    ///< pairs with y != 0.5
};

/// Bradley-Terry (RL-VLM-F's reward loss, PLARE's BCEWithLogits on (R2 - R1) vs y): `r` is the
/// L x 2B matrix of per-step predicted rewards, column k < B the first segment of pair k and
/// column B + k its second; R_k = sum_t r(t, k) and x_k = R_{B+k} - R_k;
///   loss = (1/B) sum_k w_k [y_k softplus(-x_k) + (1 - y_k) softplus(x_k)]
/// (y = 1: the second segment preferred; equal labels as y = 0.5, a soft 50/50 target).
/// `d_r(t, k)` = dloss/dr(t, k) = dloss/dR_k, constant over t.
template <Real S>
bradley_terry_result bradley_terry(const_matrix_ref<S> r, std::span<const S> y,
                                   std::span<const S> w, matrix<S>& d_r) {
  const index b = r.cols() / 2, l = r.rows();
  if (!(r.cols() == 2 * b && b > 0)) [[unlikely]]
    throw usage_error("rewards",
                      "need 2B columns (the pairs' two segments), got " + std::to_string(r.cols()));
  detail::require_batch(y.size(), static_cast<std::size_t>(b), "y");
  detail::require_batch(w.size(), static_cast<std::size_t>(b), "weights");
  if (d_r.rows() != l || d_r.cols() != 2 * b) d_r.resize(l, 2 * b);
  bradley_terry_result out;
  double loss = 0;
  index right = 0;
  for (index k = 0; k < b; ++k) {
    double r1 = 0, r2 = 0;
    for (index t = 0; t < l; ++t) {
      r1 += static_cast<double>(r(t, k));
      r2 += static_cast<double>(r(t, b + k));
    }
    const double x = r2 - r1, yk = static_cast<double>(y[static_cast<std::size_t>(k)]);
    const double wk = static_cast<double>(w[static_cast<std::size_t>(k)]);
    loss += wk * (yk * detail::softplus(-x) + (1 - yk) * detail::softplus(x));
    const double g = wk * (detail::sigmoid(x) - yk) / static_cast<double>(b);  // dloss/dx
    d_r.col(k).setConstant(static_cast<S>(-g));
    d_r.col(b + k).setConstant(static_cast<S>(g));
    if (yk != 0.5) {
      ++out.decided;
      right += (x > 0) == (yk > 0.5) ? 1 : 0;
    }
  }
  out.loss = loss / static_cast<double>(b);
  out.accuracy = out.decided ? static_cast<double>(right) / static_cast<double>(out.decided) : 0.0;
  return out;
}

/// IQL's value loss: expectile regression of V(s) onto the target Q(s, a) with u = q - v,
///   loss = (1/B) sum_b |tau - [u_b < 0]| u_b^2,   d_v = dloss/dv = -(2/B) |tau - [u < 0]| u.
/// tau = 0.7 (PLARE's RL-VLM-F): an upper expectile, V tracks the better in-data actions.
template <Real S>
double expectile_loss(std::span<const S> q, std::span<const S> v, double tau, std::span<S> d_v) {
  detail::require_batch(v.size(), q.size(), "v");
  detail::require_batch(d_v.size(), q.size(), "d_v");
  if (!(tau > 0 && tau < 1)) [[unlikely]]
    throw usage_error("expectile", "must lie in (0, 1), got " + std::to_string(tau));
  const double n = static_cast<double>(q.size());
  double loss = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const double u = static_cast<double>(q[i]) - static_cast<double>(v[i]);
    const double wt = u < 0 ? 1 - tau : tau;
    loss += wt * u * u;
    d_v[i] = static_cast<S>(-2 * wt * u / n);
  }
  return loss / n;
}

/// A Q function's loss: (1/B) sum_b (q_b - target_b)^2, d_q = (2/B)(q - target).
template <Real S>
double squared_td_loss(std::span<const S> q, std::span<const S> target, std::span<S> d_q) {
  detail::require_batch(target.size(), q.size(), "target");
  detail::require_batch(d_q.size(), q.size(), "d_q");
  const double n = static_cast<double>(q.size());
  double loss = 0;
  for (std::size_t i = 0; i < q.size(); ++i) {
    const double e = static_cast<double>(q[i]) - static_cast<double>(target[i]);
    loss += e * e;
    d_q[i] = static_cast<S>(2 * e / n);
  }
  return loss / n;
}

/// AWR's weights exp(adv / beta) clipped at `max_weight` (IQL; beta = 1/3 and 100 in PLARE's
/// RL-VLM-F, i.e. exp(3 adv) as in IQL's temperature 3). Returns their mean.
template <Real S>
double awr_weights(std::span<const S> advantage, double beta, double max_weight,
                   std::span<S> weight) {
  detail::require_batch(weight.size(), advantage.size(), "weights");
  if (!(beta > 0)) [[unlikely]]
    throw usage_error("beta", "must be positive, got " + std::to_string(beta));
  double sum = 0;
  for (std::size_t i = 0; i < advantage.size(); ++i) {
    const double wi = std::min(std::exp(static_cast<double>(advantage[i]) / beta), max_weight);
    weight[i] = static_cast<S>(wi);
    sum += wi;
  }
  return advantage.empty() ? 0.0 : sum / static_cast<double>(advantage.size());
}

/// AWR's policy loss on the per-sample log-likelihoods `logp` (CPL's surrogate -||mu - a||^2):
///   loss = -(1/B) sum_b w_b logp_b,   d_logp = -w / B
/// (the weights are constants: no gradient flows into the critics).
template <Real S>
double awr_loss(std::span<const S> logp, std::span<const S> weight, std::span<S> d_logp) {
  detail::require_batch(weight.size(), logp.size(), "weights");
  detail::require_batch(d_logp.size(), logp.size(), "d_logp");
  const double n = static_cast<double>(logp.size());
  double loss = 0;
  for (std::size_t i = 0; i < logp.size(); ++i) {
    loss -= static_cast<double>(weight[i]) * static_cast<double>(logp[i]);
    d_logp[i] = static_cast<S>(-static_cast<double>(weight[i]) / n);
  }
  return loss / n;
}

PLARE_END_NAMESPACE
