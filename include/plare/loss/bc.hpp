// SPDX-License-Identifier: MIT
/// @file loss/bc.hpp
/// @brief Behaviour cloning on preference batches (algorithm.md A.5): the mean negative
///        log-likelihood over all steps of both segments (`bc_data: all`), or over the
///        preferred segments only (`bc_data: pos`).
#pragma once

#include <span>
#include <string>

#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

/// Which segments of a pair batch BC trains on.
enum class bc_data { all, preferred };

/// Mean negative log-likelihood over the selected steps of an L x 2B batch of log-likelihoods.
/// `preferred`: pair k contributes segment 1 if y_k <= 0.5 and segment 2 if y_k >= 0.5 (both
/// when equal), as CPL's `bc_data: pos`; the mean is over the selected steps.
class bc_loss {
 public:
  explicit bc_loss(bc_data data = bc_data::all) : data_(data) {}
  bc_data data() const noexcept { return data_; }

  float value_and_gradient(const_matrix_ref<float> logp, std::span<const float> y,
                           matrix_ref<float> d_logp) const {
    return static_cast<float>(impl(logp, y, d_logp));
  }
  double value_and_gradient(const_matrix_ref<double> logp, std::span<const double> y,
                            matrix_ref<double> d_logp) const {
    return impl(logp, y, d_logp);
  }

 private:
  template <Real S>
  double impl(const const_matrix_ref<S>& logp, std::span<const S> y, matrix_ref<S>& d_logp) const {
    if (!(logp.cols() % 2 == 0 && logp.cols() > 0)) [[unlikely]]
      throw usage_error("logp", "needs 2B columns, got " + std::to_string(logp.cols()));
    if (!(d_logp.rows() == logp.rows() && d_logp.cols() == logp.cols())) [[unlikely]]
      throw usage_error("d_logp", "must have the shape of logp");
    const index b = logp.cols() / 2;
    if (data_ == bc_data::all) {
      const double n = static_cast<double>(logp.size());
      d_logp.setConstant(static_cast<S>(-1.0 / n));
      return -static_cast<double>(logp.template cast<double>().sum()) / n;
    }
    if (!(static_cast<index>(y.size()) == b)) [[unlikely]]
      throw usage_error("labels", "has " + std::to_string(y.size()) + " targets for " +
                                      std::to_string(b) + " pairs");
    index count = 0;
    for (index k = 0; k < b; ++k) {
      const double yk = static_cast<double>(y[static_cast<std::size_t>(k)]);
      count += (yk <= 0.5 ? 1 : 0) + (yk >= 0.5 ? 1 : 0);
    }
    const double n = static_cast<double>(count * logp.rows());
    double total = 0;
    for (index k = 0; k < b; ++k) {
      const double yk = static_cast<double>(y[static_cast<std::size_t>(k)]);
      const bool use1 = yk <= 0.5, use2 = yk >= 0.5;
      d_logp.col(k).setConstant(use1 ? static_cast<S>(-1.0 / n) : S(0));
      d_logp.col(b + k).setConstant(use2 ? static_cast<S>(-1.0 / n) : S(0));
      if (use1) total -= static_cast<double>(logp.col(k).template cast<double>().sum());
      if (use2) total -= static_cast<double>(logp.col(b + k).template cast<double>().sum());
    }
    return total / n;
  }

  bc_data data_;
};

PLARE_END_NAMESPACE
