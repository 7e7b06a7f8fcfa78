// SPDX-License-Identifier: MIT
/// @file optim/sgd.hpp
/// @brief Stochastic gradient descent with PyTorch's semantics (torch.optim.SGD without
///        dampening or Nesterov): optional L2 weight decay and heavy-ball momentum.
#pragma once

#include <cmath>
#include <span>
#include <string>
#include <vector>

#include "plare/concepts/optimizer.hpp"
#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct sgd_options {
  double learning_rate = 1e-3;
  double momentum = 0.0;
  double weight_decay = 0.0;

  void validate() const {
    if (!(std::isfinite(learning_rate) && learning_rate >= 0)) [[unlikely]]
      throw usage_error("lr", "must be finite and >= 0, got " + std::to_string(learning_rate));
    if (!(momentum >= 0 && momentum < 1)) [[unlikely]]
      throw usage_error("momentum", "must lie in [0, 1), got " + std::to_string(momentum));
    if (!(weight_decay >= 0)) [[unlikely]]
      throw usage_error("weight_decay", "must be >= 0, got " + std::to_string(weight_decay));
  }
};

/// g += wd * p; buf = g on the first step, else momentum * buf + g; p -= lr * buf.
template <Real S>
class sgd {
 public:
  using optimizer_concept = optimizer_tag;
  using scalar_type = S;

  explicit sgd(sgd_options o = {}) : o_(o) { o_.validate(); }
  const sgd_options& options() const noexcept { return o_; }
  double learning_rate() const noexcept { return o_.learning_rate; }
  void set_learning_rate(double lr) {
    if (!(std::isfinite(lr) && lr >= 0)) [[unlikely]]
      throw usage_error("lr", "must be finite and >= 0, got " + std::to_string(lr));
    o_.learning_rate = lr;
  }
  void reset() noexcept { buf_.clear(); }

  void step(std::span<S> params, std::span<const S> grad) {
    if (!(params.size() == grad.size())) [[unlikely]]
      throw usage_error("grad", "has " + std::to_string(grad.size()) + " entries for " +
                                    std::to_string(params.size()) + " parameters");
    const S lr = static_cast<S>(o_.learning_rate), mu = static_cast<S>(o_.momentum),
            wd = static_cast<S>(o_.weight_decay);
    const bool first = buf_.size() != params.size();
    if (o_.momentum > 0 && first) buf_.assign(params.size(), S(0));
    for (std::size_t i = 0; i < params.size(); ++i) {
      S g = grad[i] + wd * params[i];
      if (o_.momentum > 0) {
        buf_[i] = first ? g : mu * buf_[i] + g;
        g = buf_[i];
      }
      params[i] -= lr * g;
    }
  }

 private:
  sgd_options o_;
  std::vector<S> buf_;
};

static_assert(Optimizer<sgd<float>, float>);
static_assert(Optimizer<sgd<double>, double>);

PLARE_END_NAMESPACE
