// SPDX-License-Identifier: MIT
/// @file select/registry.hpp
/// @brief `any_frame_selector` (any `FrameSelector`, chosen at run time) and the frame-selector
///        registry: `frame_selectors().make("plare", {})`.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "plare/core/registry.hpp"
#include "plare/select/frames.hpp"

PLARE_BEGIN_NAMESPACE

/// Any `FrameSelector`. Selection runs once per segment a VLM is shown, not in an inner loop.
class any_frame_selector {
 public:
  using frame_selector_concept = frame_selector_tag;

  template <class F>
  requires(!std::same_as<std::remove_cvref_t<F>, any_frame_selector>) explicit any_frame_selector(
      F f) {
    static_assert(check_frame_selector<F>());
    if constexpr (FrameSelector<F>) impl_ = std::make_shared<model<F>>(std::move(f));
  }
  std::vector<index> select(index length) const { return impl_->select(length); }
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
    virtual std::vector<index> select(index) const = 0;
    virtual std::string name() const = 0;
  };
  template <class F>
  struct model final : base {
    explicit model(F x) : f(std::move(x)) {}
    std::vector<index> select(index length) const override { return f.select(length); }
    std::string name() const override { return f.name(); }
    F f;
  };
  std::shared_ptr<const base> impl_;
};

/// Frame selectors by name (the program's `--frames`).
using frame_selector_registry = registry<any_frame_selector()>;

/// Adds the shipped selectors: plare (t = 0, 36, 63 for L = 64), first-middle-last, all, and
/// uniform (option frame-count).
inline void register_frame_selectors(frame_selector_registry& r) {
  r.add({"plare",
         "PLARE's three frames: positions 0, 4, 7 of linspace(0, L-1, 8)",
         {},
         [](const option_values&) { return any_frame_selector(plare_frames()); }});
  r.add({"first-middle-last", "the first, middle and last step", {}, [](const option_values&) {
           return any_frame_selector(first_middle_last{});
         }});
  r.add({"all", "every step of the segment", {}, [](const option_values&) {
           return any_frame_selector(all_frames{});
         }});
  r.add({"uniform",
         "frame-count frames at linspace(0, L-1, frame-count)",
         {integer_option("frame-count", "uniform frames: how many", 3, 1)},
         [](const option_values& o) {
           return any_frame_selector(uniform_frames(static_cast<index>(o.integer("frame-count"))));
         }});
}

/// A registry holding the shipped selectors.
inline frame_selector_registry builtin_frame_selectors() {
  frame_selector_registry r("frame selector", "frames");
  register_frame_selectors(r);
  return r;
}

PLARE_END_NAMESPACE
