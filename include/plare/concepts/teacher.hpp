// SPDX-License-Identifier: MIT
/// @file concepts/teacher.hpp
/// @brief The `Teacher` concept and its refinements `ScoredTeacher` and the thread-safety trait.
#pragma once

#include <concepts>
#include <string>

#include "plare/concepts/segment.hpp"
#include "plare/core/label.hpp"
#include "plare/core/rng.hpp"

PLARE_BEGIN_NAMESPACE

/// Opt-in tag: a teacher says `using teacher_concept = plare::teacher_tag;`, so nothing with a
/// `label` member becomes a teacher by accident, and the cheap check decides first.
struct teacher_tag {};

template <class T>
concept opts_into_teacher = requires { typename T::teacher_concept; } &&
                            std::derived_from<typename T::teacher_concept, teacher_tag>;
template <class T>
concept names_itself = requires(const T& t) {
  { t.name() } -> std::convertible_to<std::string>;
};
template <class T, class S>
concept labels_pairs = requires(T& t, const S& a, const S& b, rng& g) {
  { t.label(a, b, g) } -> std::same_as<teacher_result>;
};

/// A type T satisfies `Teacher<T, S>` for a `Segment` S if:
/// 1. `T::teacher_concept` names `plare::teacher_tag` (or a type derived from it);
/// 2. `t.name()` gives a string naming the teacher and its settings (it is stored per label);
/// 3. `t.label(a, b, g)` for `const S&` a, b and a `plare::rng&` g returns a `teacher_result`:
///    a label (y = 1 means b is preferred) or a failure. It never throws for a bad answer; a
///    failure is a result. Any randomness comes from `g`, which the caller derives per pair.
/// @code
/// struct coin_teacher {
///   using teacher_concept = plare::teacher_tag;
///   std::string name() const { return "coin"; }
///   template <plare::Segment S>
///   plare::teacher_result label(const S&, const S&, plare::rng& g) {
///     return plare::teacher_result::success(plare::bernoulli(g, 0.5) ? plare::label::second()
///                                                                     : plare::label::first());
///   }
/// };
/// @endcode
/// A teacher declares `static constexpr bool thread_safe = true;` when `label` may be called
/// from several threads at once (see `is_thread_safe_teacher`).
/// @see ScoredTeacher
template <class T, class S>
concept Teacher = Segment<S> && opts_into_teacher<T> && names_itself<T> && labels_pairs<T, S>;

/// A teacher that labels by comparing a per-segment score: `t.score(s)` (higher is better) and
/// `t.tolerance()` (scores closer than this are equal). The noisy teacher wraps these.
template <class T, class S>
concept ScoredTeacher = Teacher<T, S> && requires(const T& t, const S& s) {
  { t.score(s) } -> std::convertible_to<double>;
  { t.tolerance() } -> std::convertible_to<double>;
};

/// True if T declares `static constexpr bool thread_safe = true`.
template <class T>
inline constexpr bool is_thread_safe_teacher = requires { requires bool(T::thread_safe); };

/// Entry-point check: one plain sentence per missing requirement instead of a note tree.
template <class T, class S>
consteval bool check_teacher() {
  static_assert(Segment<S>, "plare: Teacher requirement failed: the segment type is not a plare::Segment");
  static_assert(opts_into_teacher<T>,
                "plare: Teacher requirement failed: add `using teacher_concept = plare::teacher_tag;`");
  static_assert(names_itself<T>,
                "plare: Teacher requirement failed: add `std::string name() const`");
  static_assert(labels_pairs<T, S>,
                "plare: Teacher requirement failed: add `plare::teacher_result label(const S&, const S&, "
                "plare::rng&)`");
  return true;
}

PLARE_END_NAMESPACE
