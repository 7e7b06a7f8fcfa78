// SPDX-License-Identifier: MIT
/// @file optim/registry.hpp
/// @brief `any_optimizer<S>` (any `Optimizer`, chosen at run time) and the optimizer registry:
///        `builtin_optimizers<float>().make("adam", {{"lr", 1e-4}})`.
///
/// One virtual call per training step; the element loop stays inside the concrete optimizer.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <utility>

#include "plare/core/registry.hpp"
#include "plare/optim/adam.hpp"
#include "plare/optim/sgd.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `Optimizer<·, S>`. Copies share nothing: each holds its own optimizer state.
template <Real S>
class any_optimizer {
 public:
  using optimizer_concept = optimizer_tag;
  using scalar_type = S;

  template <class O>
  requires(!std::same_as<std::remove_cvref_t<O>, any_optimizer>) explicit any_optimizer(O o) {
    static_assert(check_optimizer<O, S>());
    if constexpr (Optimizer<O, S>) impl_ = std::make_unique<model<O>>(std::move(o));
  }
  any_optimizer(const any_optimizer& o) : impl_(o.impl_->clone()) {}
  any_optimizer(any_optimizer&&) noexcept = default;
  any_optimizer& operator=(any_optimizer o) noexcept {
    impl_ = std::move(o.impl_);
    return *this;
  }

  void step(std::span<S> params, std::span<const S> grad) { impl_->step(params, grad); }
  void reset() { impl_->reset(); }
  void set_learning_rate(double lr) { impl_->set_learning_rate(lr); }

  /// The wrapped optimizer, or nullptr if it is not an O (checkpoints read Adam's moments).
  template <class O>
  O* target() noexcept {
    auto* m = dynamic_cast<model<O>*>(impl_.get());
    return m ? &m->o : nullptr;
  }

  /// The wrapped object if it is a `X`, else null (as `std::function::target`): what a name
  /// chosen at run time resolved to.
  template <class X>
  const X* target() const noexcept {
    const auto* m = dynamic_cast<const model<X>*>(impl_.get());
    return m ? &m->o : nullptr;
  }

 private:
  struct base {
    virtual ~base() = default;
    virtual void step(std::span<S>, std::span<const S>) = 0;
    virtual void reset() = 0;
    virtual void set_learning_rate(double) = 0;
    virtual std::unique_ptr<base> clone() const = 0;
  };
  template <class O>
  struct model final : base {
    explicit model(O x) : o(std::move(x)) {}
    void step(std::span<S> p, std::span<const S> g) override { o.step(p, g); }
    void reset() override { o.reset(); }
    void set_learning_rate(double lr) override { o.set_learning_rate(lr); }
    std::unique_ptr<base> clone() const override { return std::make_unique<model>(o); }
    O o;
  };
  std::unique_ptr<base> impl_;
};

template <Real S>
using optimizer_registry = registry<any_optimizer<S>()>;

/// Adds the shipped optimizers: adam (lr, beta1, beta2, eps, weight-decay) and sgd (lr,
/// momentum, weight-decay).
template <Real S>
void register_optimizers(optimizer_registry<S>& r) {
  const adam_options a{};
  r.add({"adam",
         "Adam (CPL, PLARE)",
         {real_option("lr", "learning rate", a.learning_rate, 0.0),
          real_option("beta1", "first-moment decay", a.beta1, 0.0, 1.0),
          real_option("beta2", "second-moment decay", a.beta2, 0.0, 1.0),
          real_option("eps", "denominator epsilon", a.eps, 0.0),
          real_option("weight-decay", "L2 weight decay", a.weight_decay, 0.0)},
         [](const option_values& o) {
           return any_optimizer<S>(adam<S>(adam_options{.learning_rate = o.real("lr"),
                                                        .beta1 = o.real("beta1"),
                                                        .beta2 = o.real("beta2"),
                                                        .eps = o.real("eps"),
                                                        .weight_decay = o.real("weight-decay")}));
         }});
  const sgd_options s{};
  r.add({"sgd",
         "stochastic gradient descent with optional momentum",
         {real_option("lr", "learning rate", s.learning_rate, 0.0),
          real_option("momentum", "momentum in [0, 1)", s.momentum, 0.0, 1.0),
          real_option("weight-decay", "L2 weight decay", s.weight_decay, 0.0)},
         [](const option_values& o) {
           return any_optimizer<S>(sgd<S>(sgd_options{.learning_rate = o.real("lr"),
                                                      .momentum = o.real("momentum"),
                                                      .weight_decay = o.real("weight-decay")}));
         }});
}

/// A registry holding the shipped optimizers.
template <Real S>
optimizer_registry<S> builtin_optimizers() {
  optimizer_registry<S> r("optimizer", "optimizer");
  register_optimizers(r);
  return r;
}

PLARE_END_NAMESPACE
