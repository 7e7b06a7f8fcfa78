// SPDX-License-Identifier: MIT
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <span>
#include <vector>
#include <plare/teacher/oracle.hpp>
#include <plare/teacher/regret.hpp>

#include "teacher_fixture.hpp"

namespace {
plare::task_registry point_mass_registry() {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  return reg;
}
}  // namespace

static_assert(plare::ScoredTeacher<plare::oracle_teacher<plare::regret_score<double>>,
                                   plare::segment_view<double>>);

TEST_CASE(
    "rollout value: V(s) is the expert's discounted return from s, exactly, on the expert's own "
    "episode") {
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  plare::behaviour_options opt;
  opt.episodes = 3;
  opt.noise = 0.0;  // the noiseless expert: its data are its own rollouts
  plare::rng g(5);
  const auto ds = plare::generate_dataset(task, env, opt, g);
  const double gamma = 0.99;
  plare::rollout_value<double> v(
      ds, [&] { return task.make_environment({}); }, task.policies.at("expert"), gamma);
  for (plare::index e = 0; e < ds.episode_count(); ++e) {
    const auto ep = ds.episode(e);
    for (plare::index t : {plare::index{0}, plare::index{7}, ep.length - 1}) {
      double expect = 0, w = 1;
      for (plare::index k = t; k < ep.length; ++k, w *= gamma)
        expect += w * ds.rewards()(0, ep.begin + k);
      CHECK(v.value(ep.begin + t) == doctest::Approx(expect).epsilon(1e-12));
    }
  }
  const auto st = v.stats();
  CHECK(st.rollouts == 9);
  (void)v.value(ds.episode(0).begin);
  CHECK(v.stats().hits == 1);  // cached
  CHECK(v.stats().rollouts == 9);
}

TEST_CASE(
    "regret score: CPL's rl_sum, the same values on worker threads, and it ranks the expert above "
    "the biased policy") {
  const auto& ds = plare_test::point_mass_data();  // half expert, half biased, noise 0.3
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  auto make = [&] { return task.make_environment({}); };
  auto serial =
      std::make_shared<plare::rollout_value<double>>(ds, make, task.policies.at("expert"));
  auto threaded =
      std::make_shared<plare::rollout_value<double>>(ds, make, task.policies.at("expert"));
  plare::rng g(3);
  const auto pairs = plare::sample_uniform_pairs(ds, 200, 16, g);
  threaded->prefetch(threaded->segment_ends(pairs), 3);
  CHECK(threaded->stats().rollouts <= 800);
  CHECK(threaded->stats().rollouts > 700);  // few pairs share an end state
  plare::regret_score<double> rs{serial}, rt{threaded};
  plare::index agree_with_return = 0;
  for (const auto& p : pairs) {
    const plare::segment_view<double> a(ds, p.first), b(ds, p.second);
    const double sa = rs(a);
    CHECK(sa == rt(a));  // bit for bit whichever thread computed V
    const double ret = a.rewards().leftCols(15).sum();
    CHECK(sa == doctest::Approx(ret + serial->value(a.global_begin() + 15) -
                                serial->value(a.global_begin())));
    const double ra = plare::partial_return{}(a), rb = plare::partial_return{}(b);
    agree_with_return += ((rs(b) > sa) == (rb > ra));
  }
  const auto hits_before = threaded->stats().rollouts;
  for (const auto& p : pairs) (void)rt(plare::segment_view<double>(ds, p.first));
  CHECK(threaded->stats().rollouts == hits_before);  // all prefetched
  // the two scores agree on many pairs, not all: the regret does not reward where a segment is
  MESSAGE("regret and partial return agree on " << agree_with_return << " of " << pairs.size()
                                                << " pairs");
  CHECK(agree_with_return > 100);
  CHECK(agree_with_return < 200);
  // expert episodes have higher regret scores than biased ones (behaviour index per step)
  const auto& which = ds.extras().at("behaviour");
  double expert_sum = 0, biased_sum = 0;
  plare::index ne = 0, nb = 0;
  for (plare::index e = 0; e < 40; ++e) {
    const auto ep = ds.episode(e);
    const plare::segment_view<double> s(ds, {e, 0, 16});
    (which(0, ep.begin) == 0 ? expert_sum : biased_sum) += rs(s);
    (which(0, ep.begin) == 0 ? ne : nb) += 1;
  }
  REQUIRE(ne > 5);
  REQUIRE(nb > 5);
  CHECK(expert_sum / static_cast<double>(ne) > biased_sum / static_cast<double>(nb));
}

TEST_CASE(
    "advantage score: zero on the noiseless expert's own segments, the formula, and it ranks the "
    "expert first") {
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  auto make = [&] { return task.make_environment({}); };
  {
    auto env = task.make_environment({});
    plare::behaviour_options opt;
    opt.episodes = 3;
    opt.noise = 0.0;
    plare::rng g(5);
    const auto ds = plare::generate_dataset(task, env, opt, g);
    auto v =
        std::make_shared<plare::rollout_value<double>>(ds, make, task.policies.at("expert"), 0.99);
    plare::advantage_score<double> adv{v};
    plare::regret_score<double> reg_score{v};
    double max_abs = 0, min_regret = 1e300, max_regret = -1e300;
    for (plare::index e = 0; e < ds.episode_count(); ++e)
      for (plare::index t : {plare::index{0}, plare::index{5}, plare::index{20}}) {
        const plare::segment_view<double> s(ds, {e, t, 16});
        max_abs = std::max(max_abs, std::abs(adv(s)));
        min_regret = std::min(min_regret, reg_score(s));
        max_regret = std::max(max_regret, reg_score(s));
      }
    // the expert loses nothing against itself, wherever the segment starts ...
    CHECK(max_abs < 1e-9);
    // ... while rl_sum's (1 - gamma) sum V term makes its score depend on where it is
    CHECK(max_regret - min_regret > 1e-3);
  }
  const auto& ds = plare_test::point_mass_data();  // half expert, half biased, noise 0.3
  auto v =
      std::make_shared<plare::rollout_value<double>>(ds, make, task.policies.at("expert"), 0.9);
  plare::advantage_score<double> adv{v};
  const plare::segment_view<double> s(ds, {1, 3, 12});
  double expect = 0, w = 1;
  for (plare::index t = 0; t < 11; ++t, w *= 0.9) expect += w * s.rewards()(0, t);
  expect += w * v->value(s.global_begin() + 11) - v->value(s.global_begin());
  CHECK(adv(s) == doctest::Approx(expect).epsilon(1e-12));
  const auto& which = ds.extras().at("behaviour");
  double expert_sum = 0, biased_sum = 0;
  plare::index ne = 0, nb = 0;
  for (plare::index e = 0; e < 40; ++e) {
    const auto ep = ds.episode(e);
    const plare::segment_view<double> seg(ds, {e, 0, 16});
    (which(0, ep.begin) == 0 ? expert_sum : biased_sum) += adv(seg);
    (which(0, ep.begin) == 0 ? ne : nb) += 1;
  }
  REQUIRE(ne > 5);
  REQUIRE(nb > 5);
  CHECK(expert_sum / static_cast<double>(ne) > biased_sum / static_cast<double>(nb));
}

TEST_CASE(
    "rollout value with extra noisy rollouts: the best return, never below the policy's own, "
    "above it where the policy is weak, the same on worker threads") {
  const auto& ds = plare_test::point_mass_data();  // half expert, half biased, noise 0.3
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  auto make = [&] { return task.make_environment({}); };
  // valued under the biased policy, which noise can beat: V must then rise at some states
  const auto& biased = task.policies.at("biased");
  plare::rollout_value<double> one(ds, make, biased, 0.99);
  plare::rollout_value<double> best(ds, make, biased, 0.99, 4, 0.5);
  plare::rollout_value<double> threaded(ds, make, biased, 0.99, 4, 0.5);
  CHECK(best.extra_rollouts() == 4);
  CHECK(best.rollout_noise() == 0.5);
  std::vector<plare::index> steps;
  for (plare::index e = 0; e < 30; ++e)
    for (plare::index t : {plare::index{0}, plare::index{9}})
      steps.push_back(ds.episode(e).begin + t);
  threaded.prefetch(steps, 3);
  CHECK(threaded.stats().rollouts == 5 * static_cast<plare::index>(steps.size()));
  plare::index higher = 0;
  for (plare::index s : steps) {
    const double v1 = one.value(s), vk = best.value(s);
    CHECK(vk >= v1);  // the deterministic rollout is one of the five
    higher += vk > v1 + 1e-9;
    CHECK(vk == threaded.value(s));  // bit for bit whichever thread and order computed it
  }
  MESSAGE("the best of 5 rollouts is above the biased policy's own at "
          << higher << " of " << steps.size() << " states");
  CHECK(higher > 0);
  // rollout 1 by hand: the policy's action plus 0.5 N(0, 1) per component, drawn from the
  // stream (step, 1), clipped to [-1, 1]; its return is at most the best
  {
    const plare::index s = steps[3];
    auto env = make();
    auto pol = biased(env);
    const auto col = ds.states().col(s);
    env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
    pol.reset();
    auto g = plare::rng::stream(static_cast<std::uint64_t>(s), 1);
    plare::vector<double> a(env.action_dim());
    double v = 0, w = 1;
    for (plare::index n = 0; n <= env.max_episode_steps(); ++n) {
      pol.act(env.observation(), a);
      for (plare::index j = 0; j < a.size(); ++j)
        a(j) = std::clamp(a(j) + 0.5 * plare::normal(g), -1.0, 1.0);
      const auto r = env.step(a);
      v += w * r.reward;
      w *= 0.99;
      if (r.done) break;
    }
    CHECK(v <= best.value(s) + 1e-12);
    plare::rollout_value<double> just_one_noisy(ds, make, biased, 0.99, 1, 0.5);
    CHECK(just_one_noisy.value(s) == std::max(v, one.value(s)));
  }
  CHECK_THROWS_WITH_AS(plare::rollout_value<double>(ds, make, biased, 0.99, -1),
                       doctest::Contains("value_rollouts"), plare::usage_error);
  CHECK_THROWS_WITH_AS(plare::rollout_value<double>(ds, make, biased, 0.99, 2, 0.0),
                       doctest::Contains("value_noise"), plare::usage_error);
}

TEST_CASE(
    "rollout value with extra rollouts only at the policy's failures: its own return where its "
    "rollout succeeds, the best of 1 + K where it does not") {
  const auto& ds = plare_test::point_mass_data();
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  auto make = [&] { return task.make_environment({}); };
  const auto& biased = task.policies.at("biased");
  plare::rollout_value<double> one(ds, make, biased, 0.99);
  plare::rollout_value<double> every(ds, make, biased, 0.99, 4, 0.5);
  plare::rollout_value<double> at_failures(ds, make, biased, 0.99, 4, 0.5,
                                           plare::extra_rollouts_at::policy_failures);
  CHECK(at_failures.extra_rollouts_from() == plare::extra_rollouts_at::policy_failures);
  CHECK(every.extra_rollouts_from() == plare::extra_rollouts_at::every_state);
  // whether the policy's own rollout from a state reaches success, by hand
  auto succeeds = [&](plare::index s) {
    auto env = make();
    auto pol = biased(env);
    const auto col = ds.states().col(s);
    env.restore_state(std::span<const double>(col.data(), static_cast<std::size_t>(col.size())));
    pol.reset();
    plare::vector<double> a(env.action_dim());
    bool ok = false;
    for (plare::index n = 0; n <= env.max_episode_steps(); ++n) {
      pol.act(env.observation(), a);
      const auto r = env.step(a);
      ok = ok || r.success;
      if (r.done) break;
    }
    return ok;
  };
  std::vector<plare::index> steps;
  for (plare::index e = 0; e < 40; ++e)
    for (plare::index t : {plare::index{0}, plare::index{15}, plare::index{30}})
      steps.push_back(ds.episode(e).begin + t);
  at_failures.prefetch(steps, 2);
  plare::index failed = 0;
  for (plare::index s : steps) {
    if (succeeds(s)) {
      CHECK(at_failures.value(s) == one.value(s));
    } else {
      ++failed;
      CHECK(at_failures.value(s) == every.value(s));
    }
  }
  MESSAGE("the biased policy's rollout fails from " << failed << " of " << steps.size()
                                                    << " states");
  REQUIRE(failed > 0);
  REQUIRE(failed < static_cast<plare::index>(steps.size()));
  // one rollout from every state, four more from each failure, none else
  CHECK(at_failures.stats().rollouts == static_cast<plare::index>(steps.size()) + 4 * failed);
}

TEST_CASE("regret score: clear errors for data it cannot value") {
  const auto reg = point_mass_registry();
  const auto& task = reg.find("point-mass");
  plare::trajectory_dataset<double> no_states(4, 2, 0, true);
  CHECK_THROWS_WITH_AS(
      plare::rollout_value<double>(
          no_states, [&] { return task.make_environment({}); }, task.policies.at("expert")),
      doctest::Contains("no"), plare::usage_error);
  const auto& ds = plare_test::point_mass_data();
  CHECK_THROWS_WITH_AS(
      plare::rollout_value<double>(
          ds, [&] { return task.make_environment({}); }, task.policies.at("expert"), 1.5),
      doctest::Contains("discount"), plare::usage_error);
}
