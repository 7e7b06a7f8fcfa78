// SPDX-License-Identifier: MIT
// AsyncTeacher: models and near misses (compile time), and the shipped slow_teacher.
#include <doctest/doctest.h>

#include <plare/concepts/teacher.hpp>
#include <plare/core/segment.hpp>
#include <plare/label/slow_teacher.hpp>

namespace {
using seg = plare::segment_view<float>;

struct sync_only {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "sync"; }
  plare::teacher_result label(const seg&, const seg&, plare::rng&) { return {}; }
};
struct async_ok : sync_only {
  void submit(const seg&, const seg&, plare::rng, plare::teacher_completion done) { done({}); }
};
struct async_wrong_return : sync_only {
  bool submit(const seg&, const seg&, plare::rng, plare::teacher_completion) { return true; }
};
struct async_no_completion : sync_only {
  void submit(const seg&, const seg&, plare::rng) {}
};
struct async_untagged {  // submit alone does not make a teacher
  std::string name() const { return "x"; }
  void submit(const seg&, const seg&, plare::rng, plare::teacher_completion) {}
};
}  // namespace

static_assert(plare::AsyncTeacher<async_ok, seg>);
static_assert(plare::check_async_teacher<async_ok, seg>());
static_assert(!plare::AsyncTeacher<sync_only, seg>);
static_assert(!plare::AsyncTeacher<async_wrong_return, seg>);
static_assert(!plare::AsyncTeacher<async_no_completion, seg>);
static_assert(!plare::AsyncTeacher<async_untagged, seg>);
static_assert(plare::Teacher<plare::slow_teacher<>, seg>);
static_assert(plare::AsyncTeacher<plare::slow_teacher<>, seg>);
static_assert(plare::is_thread_safe_teacher<plare::slow_teacher<>>);
static_assert(!plare::is_thread_safe_teacher<plare::slow_teacher<sync_only>>);
