// SPDX-License-Identifier: MIT
// A teacher that lives outside the program, added to it with one registration line: linked with
// the program's objects (tests/cli/CMakeLists.txt), `plare label --teacher coin --p-second P`
// uses it, with its typed options as command-line options. `--fail-with internal` makes the
// factory throw an internal_error, so the tests can check the program's exit code 3.
#include "components.hpp"

namespace {

struct coin_teacher {
  using teacher_concept = plare::teacher_tag;
  static constexpr bool thread_safe = true;
  double p_second = 0.5;
  std::string name() const { return "coin(p=" + std::to_string(p_second) + ")"; }
  template <plare::Segment S>
  plare::teacher_result label(const S&, const S&, plare::rng& g) const {
    return plare::teacher_result::success(plare::bernoulli(g, p_second) ? plare::label::second()
                                                                        : plare::label::first());
  }
};

plare_cli::teacher_registrar reg{
    {"coin",
     "test teacher: answers 'second' with probability p-second",
     {plare::real_option("p-second", "probability of answering 'second'", 0.5, 0.0, 1.0),
      plare::text_option("fail-with", "test hook: the factory throws an error of this kind",
                         std::nullopt, {"internal"})},
     [](const plare::option_values& o, const plare::io::teacher_context& c) {
       if (o.has("fail-with")) throw plare::internal_error("the coin teacher was told to fail");
       c.settings["teacher"] = "coin";
       c.settings["p_second"] = o.real("p-second");
       return plare::any_teacher<plare::io::teacher_segment>(coin_teacher{o.real("p-second")});
     }}};

}  // namespace
