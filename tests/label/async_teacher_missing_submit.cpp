// SPDX-License-Identifier: MIT
// An asynchronous teacher whose submit lacks the completion: the check names the concept and
// the missing member.
#include <plare/concepts/teacher.hpp>
#include <plare/core/segment.hpp>

struct my_async_teacher {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "mine"; }
  plare::teacher_result label(const plare::segment_view<float>&, const plare::segment_view<float>&,
                              plare::rng&) {
    return plare::teacher_result::success(plare::label::first());
  }
#ifdef PLARE_SHOULD_COMPILE
  void submit(const plare::segment_view<float>&, const plare::segment_view<float>&, plare::rng,
              plare::teacher_completion done) {
    done(plare::teacher_result::success(plare::label::first()));
  }
#else
  void submit(const plare::segment_view<float>&, const plare::segment_view<float>&, plare::rng) {}
#endif
};

static_assert(plare::check_async_teacher<my_async_teacher, plare::segment_view<float>>());
int main() { return 0; }
