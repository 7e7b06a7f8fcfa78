// SPDX-License-Identifier: MIT
/// @file concepts/teacher.hpp
/// @brief The `Teacher` concept and its refinements `ScoredTeacher`, `AsyncTeacher` and the
///        thread-safety trait.
#pragma once

#include <concepts>
#include <functional>
#include <string>

#include "plare/concepts/segment.hpp"
#include "plare/core/label.hpp"
#include "plare/core/rng.hpp"

PLARE_BEGIN_NAMESPACE

/// Opt-in tag: a teacher says `using teacher_concept = plare::teacher_tag;`, so nothing with a
/// `label` member becomes a teacher by accident, and the cheap check decides first.
struct teacher_tag {};

namespace detail {
template <class T>
concept opts_into_teacher = requires {
  typename T::teacher_concept;
}
&&std::derived_from<typename T::teacher_concept, teacher_tag>;
template <class T>
concept names_itself = requires(const T& t) {
  { t.name() } -> std::convertible_to<std::string>;
};
template <class T, class S>
concept labels_pairs = requires(T& t, const S& a, const S& b, rng& g) {
  { t.label(a, b, g) } -> std::same_as<teacher_result>;
};
}  // namespace detail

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
concept Teacher = Segment<S> && detail::opts_into_teacher<T> && detail::names_itself<T> &&
    detail::labels_pairs<T, S>;

/// A teacher that labels by comparing a per-segment score: `t.score(s)` (higher is better) and
/// `t.tolerance()` (scores closer than this are equal). The noisy teacher wraps these.
template <class T, class S>
concept ScoredTeacher = Teacher<T, S> && requires(const T& t, const S& s) {
  { t.score(s) } -> std::convertible_to<double>;
  { t.tolerance() } -> std::convertible_to<double>;
};

/// True if T declares `static constexpr bool thread_safe = true`.
template <class T>
inline constexpr bool is_thread_safe_teacher = requires {
  requires bool(T::thread_safe);
};

/// The callback an asynchronous teacher calls with its answer.
using teacher_completion = std::function<void(teacher_result)>;

namespace detail {
template <class T, class S>
concept submits_pairs = requires(T& t, const S& a, const S& b, rng g, teacher_completion done) {
  { t.submit(a, b, std::move(g), std::move(done)) } -> std::same_as<void>;
};
}  // namespace detail

/// A teacher that answers later: an HTTP VLM client with one I/O thread driving many requests
/// (a libcurl multi handle) rather than one blocked thread per request.
///
/// A type T satisfies `AsyncTeacher<T, S>` if it satisfies `Teacher<T, S>` (the blocking `label`
/// stays available, e.g. as submit-and-wait) and:
/// 1. `t.submit(a, b, g, done)` with `const S&` a, b, a `plare::rng` g taken by value (the teacher
///    owns it while the request is out) and a `plare::teacher_completion` done, returns `void`
///    promptly: it starts the request and does not wait for the answer (it may block briefly for
///    back-pressure, e.g. a full connection pool);
/// 2. `done(result)` is called exactly once per `submit`, from any thread (possibly the I/O thread,
///    possibly inside `submit` itself), with the label or the failure. Transport retries happen
///    inside the teacher before `done`; a result that is given up on is a failure, never an
///    exception and never a made-up label;
/// 3. the caller keeps a, b and the dataset they view alive until `done` has been called; after
///    `done` the teacher holds no reference to them;
/// 4. `submit` is called from one thread at a time unless `is_thread_safe_teacher<T>`; the
///    teacher's destructor waits for (or fails) every outstanding request, so no `done` runs
///    after it returns.
/// The labelling run keeps up to `--max-in-flight` submissions outstanding and never needs a
/// thread per request.
/// @code
/// struct later_teacher {
///   using teacher_concept = plare::teacher_tag;
///   std::string name() const { return "later"; }
///   template <plare::Segment S>
///   plare::teacher_result label(const S& a, const S& b, plare::rng& g);  // blocking form
///   template <plare::Segment S>
///   void submit(const S& a, const S& b, plare::rng g, plare::teacher_completion done) {
///     queue_request(a, b, std::move(g), std::move(done));  // answered by the I/O thread
///   }
/// };
/// @endcode
template <class T, class S>
concept AsyncTeacher = Teacher<T, S> && detail::submits_pairs<T, S>;

/// Entry-point check: one plain sentence per missing requirement instead of a note tree.
template <class T, class S>
consteval bool check_teacher() {
  static_assert(check_segment<S>());
  static_assert(
      detail::opts_into_teacher<T>,
      "plare: Teacher requirement failed: add `using teacher_concept = plare::teacher_tag;`");
  static_assert(detail::names_itself<T>,
                "plare: Teacher requirement failed: add `std::string name() const`");
  static_assert(
      detail::labels_pairs<T, S>,
      "plare: Teacher requirement failed: add `plare::teacher_result label(const S&, const S&, "
      "plare::rng&)`");
  return true;
}

template <class T, class S>
consteval bool check_async_teacher() {
  static_assert(check_teacher<T, S>());
  static_assert(
      detail::submits_pairs<T, S>,
      "plare: AsyncTeacher requirement failed: add `void submit(const S&, const S&, plare::rng, "
      "plare::teacher_completion)`");
  return true;
}

PLARE_END_NAMESPACE
