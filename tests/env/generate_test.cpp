// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <plare/env/generate.hpp>
#include <plare/env/point_mass.hpp>

TEST_CASE("generate_dataset records aligned steps and is deterministic") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 20;
  opt.mix = {{"expert", 0.5}, {"biased", 0.5}};
  opt.noise = 0.1;
  plare::rng g1(3), g2(3);
  auto a = plare::generate_dataset(task, env, opt, g1);
  auto b = plare::generate_dataset(task, env, opt, g2);
  CHECK(a.episode_count() == 20);
  CHECK(a.step_count() == 20 * 50);
  CHECK(a.has_states());
  CHECK(a.observations() == b.observations());
  CHECK(a.actions() == b.actions());
  // obs[t] and state[t] are the state before action[t]: replaying action[t] from state[t]
  // reproduces obs[t+1] and reward[t].
  plare::point_mass_env env2;
  for (plare::index t = 0; t + 1 < 50; ++t) {
    std::vector<double> s(a.states().col(t).data(), a.states().col(t).data() + 5);
    env2.restore_state(s);
    CHECK(env2.observation() == a.observations().col(t));
    auto r = env2.step(a.actions().col(t));
    CHECK(env2.observation() == a.observations().col(t + 1));
    CHECK(r.reward == a.rewards()(0, t));
  }
  CHECK(a.success_rate() > 0.2);
  CHECK(a.success_rate() < 0.9);
}

TEST_CASE("generate_dataset names an unknown policy") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  plare::behaviour_options opt;
  opt.mix = {{"wizard", 1.0}};
  plare::rng g(1);
  CHECK_THROWS_WITH_AS(plare::generate_dataset(reg.find("point-mass"), env, opt, g),
                       doctest::Contains("no scripted policy 'wizard' (known: biased, expert)"), plare::config_error);
  CHECK_THROWS_WITH_AS(reg.find("nope"), doctest::Contains("unknown task 'nope' (known: point-mass)"), plare::config_error);
}
