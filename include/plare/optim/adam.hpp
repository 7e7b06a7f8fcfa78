// SPDX-License-Identifier: MIT
/// @file optim/adam.hpp
/// @brief Adam with PyTorch's semantics (torch.optim.Adam, non-amsgrad, non-fused): L2 weight
///        decay added to the gradient, bias-corrected step size, eps added after the
///        bias-corrected square root.
#pragma once

#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "plare/concepts/optimizer.hpp"
#include "plare/core/error.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

struct adam_options {
  double learning_rate = 1e-4;  ///< CPL and PLARE: 1e-4
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.0;  ///< L2 penalty added to the gradient (Adam, not AdamW)

  /// @throws usage_error naming `lr`, `beta1`, `beta2`, `eps` or `weight_decay`.
  void validate() const {
    if (!(std::isfinite(learning_rate) && learning_rate >= 0)) [[unlikely]]
      throw usage_error("lr", "must be finite and >= 0, got " + std::to_string(learning_rate));
    if (!(beta1 >= 0 && beta1 < 1)) [[unlikely]]
      throw usage_error("beta1", "must lie in [0, 1), got " + std::to_string(beta1));
    if (!(beta2 >= 0 && beta2 < 1)) [[unlikely]]
      throw usage_error("beta2", "must lie in [0, 1), got " + std::to_string(beta2));
    if (!(eps >= 0)) [[unlikely]]
      throw usage_error("eps", "must be >= 0, got " + std::to_string(eps));
    if (!(weight_decay >= 0)) [[unlikely]]
      throw usage_error("weight_decay", "must be >= 0, got " + std::to_string(weight_decay));
  }
};

/// Adam over one flat parameter vector; models `Optimizer<adam<S>, S>`.
/// Per element, at step t (counted from 1 since the last `reset`):
///   g += wd * p;  m = b1 m + (1 - b1) g;  v = b2 v + (1 - b2) g^2;
///   p -= (lr / (1 - b1^t)) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
/// The bias corrections are computed in double, the element loop in S.
template <Real S>
class adam {
 public:
  using optimizer_concept = optimizer_tag;
  using scalar_type = S;

  explicit adam(adam_options o = {}) : o_(o) { o_.validate(); }

  const adam_options& options() const noexcept { return o_; }
  double learning_rate() const noexcept { return o_.learning_rate; }
  void set_learning_rate(double lr) {
    if (!(std::isfinite(lr) && lr >= 0)) [[unlikely]]
      throw usage_error("lr", "must be finite and >= 0, got " + std::to_string(lr));
    o_.learning_rate = lr;
  }
  /// Forgets the moments and the step count (CPL recreates Adam at the end of the BC phase).
  void reset() noexcept {
    t_ = 0;
    m_.clear();
    v_.clear();
  }

  void step(std::span<S> params, std::span<const S> grad) {
    if (!(params.size() == grad.size())) [[unlikely]]
      throw usage_error("grad", "has " + std::to_string(grad.size()) + " entries for " +
                                    std::to_string(params.size()) + " parameters");
    if (m_.size() != params.size()) {
      if (!(t_ == 0)) [[unlikely]]
        throw usage_error("params", "the parameter count changed between steps");
      m_.assign(params.size(), S(0));
      v_.assign(params.size(), S(0));
    }
    ++t_;
    const double bc1 = 1.0 - std::pow(o_.beta1, static_cast<double>(t_));
    const double bc2 = 1.0 - std::pow(o_.beta2, static_cast<double>(t_));
    const S step_size = static_cast<S>(o_.learning_rate / bc1);
    const S inv_sqrt_bc2 = static_cast<S>(1.0 / std::sqrt(bc2));
    const S b1 = static_cast<S>(o_.beta1), b2 = static_cast<S>(o_.beta2);
    const S c1 = static_cast<S>(1.0 - o_.beta1), c2 = static_cast<S>(1.0 - o_.beta2);
    const S eps = static_cast<S>(o_.eps), wd = static_cast<S>(o_.weight_decay);
    S* p = params.data();
    const S* g = grad.data();
    S* m = m_.data();
    S* v = v_.data();
    const std::size_t n = params.size();
    for (std::size_t i = 0; i < n; ++i) {
      const S gi = wd != S(0) ? g[i] + wd * p[i] : g[i];
      m[i] = b1 * m[i] + c1 * gi;
      v[i] = b2 * v[i] + c2 * gi * gi;
      p[i] -= step_size * m[i] / (std::sqrt(v[i]) * inv_sqrt_bc2 + eps);
    }
  }

  /// State for checkpoints: the step count since the last reset and the two moments (empty
  /// before the first step).
  std::int64_t step_count() const noexcept { return t_; }
  const std::vector<S>& first_moment() const noexcept { return m_; }
  const std::vector<S>& second_moment() const noexcept { return v_; }
  /// Restores a saved state; `m` and `v` have equal sizes (both empty when t = 0).
  void restore(std::int64_t t, std::vector<S> m, std::vector<S> v) {
    if (!(t >= 0)) [[unlikely]]
      throw usage_error("adam.step", "must be >= 0, got " + std::to_string(t));
    if (!(m.size() == v.size())) [[unlikely]]
      throw usage_error("adam.moments", "first and second moments differ in size");
    t_ = t;
    m_ = std::move(m);
    v_ = std::move(v);
  }

 private:
  adam_options o_;
  std::int64_t t_ = 0;
  std::vector<S> m_, v_;
};

static_assert(Optimizer<adam<float>, float>);
static_assert(Optimizer<adam<double>, double>);

PLARE_END_NAMESPACE
