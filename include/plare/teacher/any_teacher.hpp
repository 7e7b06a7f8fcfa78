// SPDX-License-Identifier: MIT
/// @file teacher/any_teacher.hpp
/// @brief `any_teacher<S>`: a type-erased `Teacher` over segments S, for programs that pick a
///        teacher at run time. An HTTP round trip costs milliseconds, a virtual call nanoseconds.
#pragma once

#include <memory>
#include <string>
#include <utility>

#include "plare/concepts/teacher.hpp"

PLARE_BEGIN_NAMESPACE

template <Segment S>
class any_teacher {
 public:
  using teacher_concept = teacher_tag;

  /// Any `Teacher<T, S>`; a type that is not one gets the check's sentence saying what to add.
  template <class T>
  requires(!std::same_as<std::remove_cvref_t<T>, any_teacher>) explicit any_teacher(T t) {
    static_assert(check_teacher<T, S>());
    if constexpr (Teacher<T, S>) impl_ = std::make_shared<model<T>>(std::move(t));
  }

  std::string name() const { return impl_->name(); }
  teacher_result label(const S& a, const S& b, rng& g) const { return impl_->label(a, b, g); }
  /// Whether the wrapped teacher may be called from several threads at once.
  bool thread_safe() const noexcept { return impl_->thread_safe(); }

  /// The wrapped object if it is a `X`, else null (as `std::function::target`): what a name
  /// chosen at run time resolved to.
  template <class X>
  const X* target() const noexcept {
    const auto* m = dynamic_cast<const model<X>*>(impl_.get());
    return m ? &m->teacher : nullptr;
  }

 private:
  struct base {
    virtual ~base() = default;
    virtual std::string name() const = 0;
    virtual teacher_result label(const S&, const S&, rng&) = 0;
    virtual bool thread_safe() const noexcept = 0;
  };
  template <class T>
  struct model final : base {
    explicit model(T t) : teacher(std::move(t)) {}
    std::string name() const override { return teacher.name(); }
    teacher_result label(const S& a, const S& b, rng& g) override { return teacher.label(a, b, g); }
    bool thread_safe() const noexcept override { return is_thread_safe_teacher<T>; }
    T teacher;
  };
  std::shared_ptr<base> impl_;
};

PLARE_END_NAMESPACE
