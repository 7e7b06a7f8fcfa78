// SPDX-License-Identifier: MIT
// A teacher that forgot `label`: the check names the concept and the missing member.
#include <plare/concepts/teacher.hpp>
#include <plare/core/segment.hpp>

struct my_teacher {
  using teacher_concept = plare::teacher_tag;
  std::string name() const { return "mine"; }
#ifdef PLARE_SHOULD_COMPILE
  plare::teacher_result label(const plare::segment_view<float>&, const plare::segment_view<float>&,
                              plare::rng&) {
    return plare::teacher_result::success(plare::label::first());
  }
#endif
};

static_assert(plare::check_teacher<my_teacher, plare::segment_view<float>>());
int main() { return 0; }
