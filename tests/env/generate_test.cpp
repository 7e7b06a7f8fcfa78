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
                       doctest::Contains("no scripted policy 'wizard' (known: biased, expert)"),
                       plare::config_error);
  CHECK_THROWS_WITH_AS(reg.find("nope"),
                       doctest::Contains("unknown task 'nope' (known: point-mass)"),
                       plare::config_error);
}

TEST_CASE(
    "behaviour mixtures: components, stopping early, offsets, statistics and the --mix syntax") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 60;
  opt.components = plare::parse_behaviour_mix(
      "expert=0.5:noise=0,expert=0.25:noise=0:stop=5..9,expert=0.25:noise=0:obs2=0.3..0.3");
  REQUIRE(opt.components.size() == 3);
  CHECK(opt.components[1].stop_min == 5);
  CHECK(opt.components[1].stop_max == 9);
  CHECK(opt.components[2].offsets == std::vector<plare::observation_offset>{{2, 0.3, 0.3}});
  CHECK(plare::parse_behaviour_mix(plare::behaviour_mix_spec(opt.components)) ==
        opt.components);  // round trip
  plare::rng g(11);
  const auto res = plare::generate_behaviour(task, env, opt, g);
  const auto& ds = res.dataset;
  const auto& st = res.stats;
  REQUIRE(st.components.size() == 3);
  CHECK(st.has_reference);
  CHECK(st.components[0].episodes + st.components[1].episodes + st.components[2].episodes == 60);
  CHECK(st.components[0].share == doctest::Approx(0.5));
  // the noiseless expert is the reference: distance 0, and it always succeeds
  CHECK(st.components[0].action_distance == 0.0);
  CHECK(st.components[0].success_rate() == 1.0);
  CHECK(st.components[1].action_distance > 0.0);
  CHECK(st.components[2].action_distance > 0.0);
  CHECK(st.components[2].success_rate() <
        0.5);  // it aims 0.3 beside the goal (it may pass over it)
  const auto& which = ds.extras().at("behaviour");
  REQUIRE(which.cols() == ds.step_count());
  for (plare::index e = 0; e < ds.episode_count(); ++e) {
    const auto ep = ds.episode(e);
    const int k = static_cast<int>(which(0, ep.begin));
    CHECK(which.middleCols(ep.begin, ep.length).isConstant(which(0, ep.begin)));
    if (k == 1) {
      // holds still from a step in [5, 9] on: all later actions are zero, the 10th surely
      CHECK(ds.actions().col(ep.begin + 10).isZero());
      CHECK(ds.actions().col(ep.begin + ep.length - 1).isZero());
      CHECK_FALSE(ds.actions().col(ep.begin + 4).isZero());
    }
  }
  // errors name the option and the entry
  CHECK_THROWS_WITH_AS(plare::parse_behaviour_mix("expert=x"),
                       doctest::Contains("weight of 'expert'"), plare::usage_error);
  CHECK_THROWS_WITH_AS(plare::parse_behaviour_mix("expert:stop=9..3"),
                       doctest::Contains("step range"), plare::usage_error);
  CHECK_THROWS_WITH_AS(plare::parse_behaviour_mix("expert:speed=2"),
                       doctest::Contains("unknown key 'speed'"), plare::usage_error);
  CHECK_THROWS_WITH_AS(plare::parse_behaviour_mix("expert,,biased"),
                       doctest::Contains("empty entry"), plare::usage_error);
  plare::behaviour_options bad;
  bad.components = plare::parse_behaviour_mix("expert:obs9=0..1");
  plare::rng g2(1);
  CHECK_THROWS_WITH_AS(plare::generate_behaviour(task, env, bad, g2),
                       doctest::Contains("observation index 9"), plare::usage_error);
}

TEST_CASE("behaviour mixtures: the simple form draws the random numbers it always did") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options simple;
  simple.episodes = 10;
  simple.mix = {{"expert", 0.5}, {"biased", 0.5}};
  plare::behaviour_options full = simple;
  full.components = task.default_components();
  plare::rng g1(4), g2(4);
  const auto a = plare::generate_dataset(task, env, simple, g1);
  const auto b = plare::generate_dataset(task, env, full, g2);
  CHECK(a.actions() == b.actions());
  CHECK(a.observations() == b.observations());
}
