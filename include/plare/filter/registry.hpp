// SPDX-License-Identifier: MIT
/// @file filter/registry.hpp
/// @brief `any_label_filter` (any `LabelFilter`, chosen at run time) and the label-filter
///        registry: `label_filters().make("ignore-equal", {})`.
///
/// A filter runs once per labelled pair when the training pairs are made, never in the training
/// loop, so type erasure costs nothing that matters here.
#pragma once

#include <memory>
#include <string>
#include <utility>

#include "plare/core/registry.hpp"
#include "plare/filter/label_filters.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `LabelFilter`.
class any_label_filter {
 public:
  using label_filter_concept = label_filter_tag;

  template <class F>
  requires(!std::same_as<std::remove_cvref_t<F>, any_label_filter>) explicit any_label_filter(F f) {
    static_assert(check_label_filter<F>());
    if constexpr (LabelFilter<F>) impl_ = std::make_shared<model<F>>(std::move(f));
  }
  bool keep(label l) const { return impl_->keep(l); }
  double weight(label l) const { return impl_->weight(l); }
  double target(label l) const { return impl_->target(l); }
  std::string name() const { return impl_->name(); }

  /// The wrapped object if it is a `X`, else null (as `std::function::target`): what a name
  /// chosen at run time resolved to.
  template <class X>
  const X* target() const noexcept {
    const auto* m = dynamic_cast<const model<X>*>(impl_.get());
    return m ? &m->f : nullptr;
  }

 private:
  struct base {
    virtual ~base() = default;
    virtual bool keep(label) const = 0;
    virtual double weight(label) const = 0;
    virtual double target(label) const = 0;
    virtual std::string name() const = 0;
  };
  template <class F>
  struct model final : base {
    explicit model(F x) : f(std::move(x)) {}
    bool keep(label l) const override { return f.keep(l); }
    double weight(label l) const override { return f.weight(l); }
    double target(label l) const override { return f.target(l); }
    std::string name() const override { return f.name(); }
    F f;
  };
  std::shared_ptr<const base> impl_;
};

/// Label filters by name (the program's `--filter`).
using label_filter_registry = registry<any_label_filter()>;

/// Adds the shipped filters: ignore-equal (PLARE), drop-equal, soft-equal (CPL).
inline void register_label_filters(label_filter_registry& r) {
  r.add({"ignore-equal",
         "PLARE: equal pairs get weight 0 (kept in the batch and the BC phase)",
         {},
         [](const option_values&) { return any_label_filter(ignore_equal{}); }});
  r.add(
      {"drop-equal", "equal pairs are removed from the training set", {}, [](const option_values&) {
         return any_label_filter(drop_equal{});
       }});
  r.add({"soft-equal", "CPL: equal pairs train towards y = 0.5", {}, [](const option_values&) {
           return any_label_filter(soft_equal{});
         }});
}

/// A registry holding the shipped filters.
inline label_filter_registry builtin_label_filters() {
  label_filter_registry r("label filter", "filter");
  register_label_filters(r);
  return r;
}

PLARE_END_NAMESPACE
