// SPDX-License-Identifier: MIT
/// @file loss/registry.hpp
/// @brief `any_preference_loss<S>` (any `PreferenceLoss`, chosen at run time) and the preference
///        loss registry: `preference_losses<float>().make("cpl", {{"alpha", 0.1}})`.
///
/// The loss is called once per training step on the whole batch, so one virtual call per step
/// costs nothing next to the batch's forward and backward passes.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <utility>

#include "plare/core/registry.hpp"
#include "plare/loss/cpl.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `PreferenceLoss<·, S>`.
template <Real S>
class any_preference_loss {
 public:
  using preference_loss_concept = preference_loss_tag;

  template <class L>
  requires(!std::same_as<std::remove_cvref_t<L>, any_preference_loss>) explicit any_preference_loss(
      L l) {
    static_assert(check_preference_loss<L, S>());
    if constexpr (PreferenceLoss<L, S>) impl_ = std::make_shared<model<L>>(std::move(l));
  }
  S value_and_gradient(const_matrix_ref<S> logp, std::span<const S> y, std::span<const S> w,
                       matrix_ref<S> d_logp) const {
    return impl_->value_and_gradient(logp, y, w, d_logp);
  }

  /// The wrapped object if it is a `X`, else null (as `std::function::target`): what a name
  /// chosen at run time resolved to.
  template <class X>
  const X* target() const noexcept {
    const auto* m = dynamic_cast<const model<X>*>(impl_.get());
    return m ? &m->l : nullptr;
  }

 private:
  struct base {
    virtual ~base() = default;
    virtual S value_and_gradient(const_matrix_ref<S>, std::span<const S>, std::span<const S>,
                                 matrix_ref<S>) const = 0;
  };
  template <class L>
  struct model final : base {
    explicit model(L x) : l(std::move(x)) {}
    S value_and_gradient(const_matrix_ref<S> logp, std::span<const S> y, std::span<const S> w,
                         matrix_ref<S> d_logp) const override {
      return static_cast<S>(l.value_and_gradient(logp, y, w, d_logp));
    }
    L l;
  };
  // a loss may keep scratch between calls: each any_preference_loss owns its own
  std::shared_ptr<const base> impl_;
};

template <Real S>
using preference_loss_registry = registry<any_preference_loss<S>()>;

/// Adds the shipped losses: cpl (options alpha, bias, discount).
template <Real S>
void register_preference_losses(preference_loss_registry<S>& r) {
  const cpl_options d{};
  r.add({"cpl",
         "CPL's contrastive loss on the segments' summed log-likelihoods",
         {real_option("alpha", "temperature alpha", d.alpha, 0.0),
          real_option("bias", "contrastive bias lambda in (0, 1]", d.contrastive_bias, 0.0, 1.0),
          real_option("discount", "per-step discount gamma in (0, 1]", d.discount, 0.0, 1.0)},
         [](const option_values& o) {
           return any_preference_loss<S>(cpl_loss(cpl_options{.alpha = o.real("alpha"),
                                                              .contrastive_bias = o.real("bias"),
                                                              .discount = o.real("discount")}));
         }});
}

/// A registry holding the shipped losses.
template <Real S>
preference_loss_registry<S> builtin_preference_losses() {
  preference_loss_registry<S> r("preference loss", "loss");
  register_preference_losses(r);
  return r;
}

PLARE_END_NAMESPACE
