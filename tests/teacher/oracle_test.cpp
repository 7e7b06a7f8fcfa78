// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/teacher/any_teacher.hpp>
#include <plare/teacher/oracle.hpp>

#include "teacher_fixture.hpp"

using seg = plare::segment_view<double>;
using return_oracle = plare::oracle_teacher<plare::partial_return>;

static_assert(plare::Teacher<return_oracle, seg>);
static_assert(plare::ScoredTeacher<return_oracle, seg>);
static_assert(plare::is_thread_safe_teacher<return_oracle>);
static_assert(plare::Teacher<plare::any_teacher<seg>, seg>);

TEST_CASE("the return oracle prefers the segment with the larger sum of rewards") {
  const auto& ds = plare_test::point_mass_data();
  return_oracle oracle(plare::partial_return{});
  plare::rng g(1);
  auto pairs = plare::sample_uniform_pairs(ds, 200, 16, g);
  for (const auto& p : pairs) {
    seg a(ds, p.first), b(ds, p.second);
    const double ra = a.rewards().sum(), rb = b.rewards().sum();
    const auto r = oracle.label(a, b, g);
    REQUIRE(r.ok());
    CHECK(r.value->value == (rb > ra ? plare::preference::second : plare::preference::first));
  }
  CHECK(oracle.name() == "oracle(return)");
}

TEST_CASE("ties within the tolerance are equal") {
  using O = return_oracle;
  CHECK(O::compare(1.0, 1.05, 0.1).is_equal());
  CHECK(O::compare(1.0, 1.2, 0.1) == plare::label::second());
  CHECK(O::compare(1.2, 1.0, 0.1) == plare::label::first());
  CHECK(O::compare(1.0, 1.0, 0.0).is_equal());
  CHECK_THROWS_AS(O(plare::partial_return{}, -1.0), plare::config_error);
  const auto& ds = plare_test::point_mass_data();
  seg a(ds, {0, 0, 8});
  plare::rng g(2);
  CHECK(O(plare::partial_return{}, 1e9).label(a, a, g).value->is_equal());
}

TEST_CASE(
    "the agreement oracle scores 0 for the reference's own actions and prefers expert segments") {
  const auto& ds = plare_test::point_mass_data();
  auto expert = [](plare::const_vector_ref<double> o, plare::vector_ref<double> a) {
    plare::point_mass_expert(o, a);
  };
  plare::oracle_teacher oracle(plare::reference_agreement{expert, "expert"});
  CHECK(oracle.name() == "oracle(agreement(expert))");
  // a clean expert episode has score 0
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 1;
  opt.noise = 0.0;
  plare::rng g(3);
  const auto clean = plare::generate_dataset(reg.find("point-mass"), env, opt, g);
  CHECK(oracle.score(seg(clean, {0, 0, 10})) == 0.0);
  CHECK(oracle.score(seg(ds, {0, 0, 10})) < 0.0);  // noisy behaviour data
}

TEST_CASE("any_teacher erases the type and keeps thread safety") {
  const auto& ds = plare_test::point_mass_data();
  plare::any_teacher<seg> t{return_oracle(plare::partial_return{})};
  CHECK(t.thread_safe());
  CHECK(t.name() == "oracle(return)");
  plare::rng g(1);
  CHECK(t.label(seg(ds, {0, 0, 8}), seg(ds, {1, 0, 8}), g).ok());
}
