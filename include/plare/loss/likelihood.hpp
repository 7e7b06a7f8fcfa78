// SPDX-License-Identifier: MIT
/// @file loss/likelihood.hpp
/// @brief CPL's per-step log-likelihood of a deterministic (Tanh) policy (algorithm.md A.1):
///        log pi(a|s) := -sum_k (mu_k(s) - a_k)^2, a unit-variance Gaussian surrogate without
///        the 1/2 factor and without the normalising constant.
#pragma once

#include <algorithm>

#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// CPL clips dataset actions to +-(1 - 1e-5) when it loads them (`action_eps`).
inline constexpr double action_clip_eps = 1e-5;

/// Writes log pi(a_c|s_c) for each column c of the A x N means `mu` and actions `a` into the
/// N entries of `logp` (any shape with N entries, column-major: a batch's L x 2B matrix has
/// exactly the layout of its D x (2BL) columns), and keeps `diff = mu - a` for the gradient.
template <Real S>
void squared_error_log_likelihood(const_matrix_ref<S> mu, const_matrix_ref<S> a, matrix<S>& diff,
                                  matrix_ref<S> logp) {
  if (!(mu.rows() == a.rows() && mu.cols() == a.cols())) [[unlikely]]
    throw usage_error("actions", "means are " + std::to_string(mu.rows()) + "x" +
                                     std::to_string(mu.cols()) + ", actions " +
                                     std::to_string(a.rows()) + "x" + std::to_string(a.cols()));
  if (!(logp.size() == mu.cols())) [[unlikely]]
    throw usage_error("logp", "has " + std::to_string(logp.size()) + " entries for " +
                                  std::to_string(mu.cols()) + " steps");
  if (diff.rows() != mu.rows() || diff.cols() != mu.cols()) diff.resize(mu.rows(), mu.cols());
  diff.noalias() = mu - a;
  // a batch's logp buffer is contiguous; a strided Ref (a block) is handled column by column
  if (logp.outerStride() == logp.rows() || logp.cols() == 1) {
    Eigen::Map<row_vector<S>> l(logp.data(), mu.cols());
    l.noalias() = -diff.colwise().squaredNorm();
  } else {
    for (index c = 0; c < mu.cols(); ++c)
      logp(c % logp.rows(), c / logp.rows()) = -diff.col(c).squaredNorm();
  }
}

/// Chain rule through the log-likelihood: d_mu(:, c) = -2 * d_logp(c) * diff(:, c).
template <Real S>
void squared_error_backward(const matrix<S>& diff, const_matrix_ref<S> d_logp, matrix<S>& d_mu) {
  if (!(d_logp.size() == diff.cols())) [[unlikely]]
    throw usage_error("d_logp", "has " + std::to_string(d_logp.size()) + " entries for " +
                                    std::to_string(diff.cols()) + " steps");
  if (d_mu.rows() != diff.rows() || d_mu.cols() != diff.cols())
    d_mu.resize(diff.rows(), diff.cols());
  for (index c = 0; c < diff.cols(); ++c) {
    const S s = S(-2) * d_logp(c % d_logp.rows(), c / d_logp.rows());
    d_mu.col(c).noalias() = s * diff.col(c);
  }
}

/// Clips actions to +-(1 - eps) in place (CPL's loading step).
template <Real S>
void clip_actions(matrix_ref<S> a, double eps = action_clip_eps) {
  const S hi = static_cast<S>(1.0 - eps);
  a = a.cwiseMax(-hi).cwiseMin(hi);
}

PLARE_END_NAMESPACE
