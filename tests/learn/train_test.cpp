// SPDX-License-Identifier: MIT
// Trainer: batch gather, schedule, determinism, resume, callbacks, configuration errors.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstring>
#include <span>
#include <vector>
#include <plare/eval/evaluate.hpp>
#include <plare/train/callbacks.hpp>
#include <plare/train/trainer.hpp>

#include "learn_test_util.hpp"

namespace {
plare::train_config tiny_config() {
  plare::train_config c;
  c.hidden = {16, 16};
  c.dropout = 0.2;
  c.batch = 8;
  c.steps = 40;
  c.bc_steps = 10;
  c.warmup_steps = 20;
  c.lr = 1e-3;
  c.seed = 5;
  return c;
}
struct fixture {
  plare::trajectory_dataset<float> ds = plare_test::point_mass_data<float>(30, 1);
  std::vector<plare::training_pair> pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 60, 8, 2), plare::soft_equal{});
};
bool same_bits(std::span<const float> a, std::span<const float> b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size_bytes()) == 0;
}
}  // namespace

TEST_CASE("pair_batch: one contiguous copy per segment, CPL's layout, actions clipped") {
  fixture f;
  plare::pair_batch<float> b(f.ds, f.pairs, 4);
  const std::vector<plare::index> idx{3, 0, 7, 7};
  b.gather(idx);
  const plare::index L = b.segment_length();
  for (plare::index k = 0; k < 4; ++k) {
    const auto& p = f.pairs[static_cast<std::size_t>(idx[static_cast<std::size_t>(k)])];
    const plare::segment_view<float> s1(f.ds, p.pair.first), s2(f.ds, p.pair.second);
    CHECK(b.obs.middleCols(k * L, L) == s1.observations());
    CHECK(b.obs.middleCols((4 + k) * L, L) == s2.observations());
    const plare::matrix<float> a2 = s2.actions().cwiseMax(-(1 - 1e-5f)).cwiseMin(1 - 1e-5f);
    CHECK(b.act.middleCols((4 + k) * L, L) == a2);
    CHECK(b.y[static_cast<std::size_t>(k)] == static_cast<float>(p.y));
  }
  CHECK(b.act.cwiseAbs().maxCoeff() < 1.0f);
}

TEST_CASE("trainer: bad configuration values give errors naming the option") {
  fixture f;
  auto expect_option = [&](plare::train_config c, const std::string& option) {
    CAPTURE(option);
    try {
      plare::trainer<float> t(c, f.ds, f.pairs);
      FAIL("accepted");
    } catch (const plare::config_error& e) {
      CHECK(e.option() == option);
    }
  };
  auto c = tiny_config();
  c.cpl.contrastive_bias = 0.0;
  expect_option(c, "bias");
  c = tiny_config();
  c.dropout = -0.5;
  expect_option(c, "dropout");
  c = tiny_config();
  c.hidden = {};
  expect_option(c, "hidden");
  c = tiny_config();
  c.batch = 61;  // 60 pairs
  expect_option(c, "batch");
  c = tiny_config();
  c.lr = 0;
  expect_option(c, "lr");
}

TEST_CASE("trainer: the two-phase schedule of CPL") {
  fixture f;
  auto c = tiny_config();
  c.bc_steps = 10;
  c.warmup_steps = 20;
  plare::trainer<float> t(c, f.ds, f.pairs);
  CHECK(t.learning_rate_at(0) == doctest::Approx(1e-3));
  CHECK(t.learning_rate_at(9) == doctest::Approx(1e-3));
  CHECK(t.learning_rate_at(10) == doctest::Approx(1e-3 / 20));  // first CPL update: base / warmup
  CHECK(t.learning_rate_at(19) == doctest::Approx(1e-3 / 2));
  CHECK(t.learning_rate_at(29) == doctest::Approx(1e-3));
  CHECK(t.learning_rate_at(100) == doctest::Approx(1e-3));
  std::vector<plare::step_stats> log;
  for (int i = 0; i < 10; ++i) log.push_back(t.train_step());
  CHECK(log[9].bc_phase);
  CHECK(log[9].cpl_loss == 0.0);           // not used in the BC phase, logged as 0
  CHECK(t.optimizer().step_count() == 0);  // Adam recreated after step bc_steps - 1
  CHECK(std::string(t.phase()) == "cpl");
  const auto s = t.train_step();
  CHECK_FALSE(s.bc_phase);
  CHECK(s.cpl_loss > 0.0);
  CHECK(t.optimizer().step_count() == 1);
  // the pitfall: bc_steps = 0 means no warm-up, no reset
  c.bc_steps = 0;
  plare::trainer<float> t0(c, f.ds, f.pairs);
  CHECK(t0.learning_rate_at(0) == doctest::Approx(1e-3));
  t0.train_step();
  CHECK(t0.optimizer().step_count() == 1);
  // BC: constant rate, never the CPL loss
  c.algo = plare::algorithm::bc;
  c.bc_steps = 10;
  plare::trainer<float> tb(c, f.ds, f.pairs);
  CHECK(tb.learning_rate_at(15) == doctest::Approx(1e-3));
  for (int i = 0; i < 12; ++i) CHECK(tb.train_step().bc_phase);
}

TEST_CASE("trainer: same seed gives identical weights bit for bit; another seed does not") {
  fixture f;
  plare::trainer<float> a(tiny_config(), f.ds, f.pairs), b(tiny_config(), f.ds, f.pairs);
  auto c2 = tiny_config();
  c2.seed = 6;
  plare::trainer<float> c(c2, f.ds, f.pairs);
  a.run();
  b.run();
  c.run();
  CHECK(a.step() == 40);
  CHECK(same_bits(a.policy().parameters(), b.policy().parameters()));
  CHECK_FALSE(same_bits(a.policy().parameters(), c.policy().parameters()));
}

TEST_CASE("trainer: stopping at step k and restoring the state equals an unbroken run") {
  fixture f;
  plare::trainer<float> full(tiny_config(), f.ds, f.pairs);
  full.run();
  for (plare::index k : {5, 10, 23}) {  // inside the BC phase, at the switch, inside the CPL phase
    CAPTURE(k);
    plare::trainer<float> first(tiny_config(), f.ds, f.pairs);
    for (plare::index i = 0; i < k; ++i) first.train_step();
    plare::trainer<float> resumed(tiny_config(), f.ds, f.pairs);
    auto p = resumed.policy().parameters();
    std::copy(first.policy().parameters().begin(), first.policy().parameters().end(), p.begin());
    resumed.optimizer().restore(first.optimizer().step_count(), first.optimizer().first_moment(),
                                first.optimizer().second_moment());
    resumed.restore(first.state());
    resumed.run();
    CHECK(same_bits(full.policy().parameters(), resumed.policy().parameters()));
  }
}

TEST_CASE("trainer: callbacks log, evaluate every K steps and stop early") {
  fixture f;
  plare::trainer<float> t(tiny_config(), f.ds, f.pairs);
  std::vector<plare::index> logged;
  plare::log_every logger{10, [&](const plare::step_stats& s) { logged.push_back(s.step); }};
  plare::evaluate_every eval{
      15, [](plare::trainer<float>& tr) { return static_cast<double>(tr.step()); }, true};
  int calls = 0;
  plare::early_stop stopper{5, 2, [&](plare::trainer<float>&) { return ++calls == 1 ? 1.0 : 0.0; }};
  struct counter {
    int n = 0;
    void on_step(const plare::step_stats&) { ++n; }
  } count;
  const plare::index ran = t.run(logger, eval, stopper, count);
  // the metric improves once (step 5), then stalls at steps 10 and 15: stop after update 15
  CHECK(ran == 15);
  CHECK(count.n == 15);
  CHECK(logged == std::vector<plare::index>{9});
  REQUIRE(eval.history.size() == 2);
  CHECK(eval.history[0].first == 0);
  CHECK(eval.history[1].first == 15);
}

TEST_CASE("evaluation: success rate over seeded episodes; CPL's reporting protocol") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  auto expert = task.policies.at("expert")(env);
  auto biased = task.policies.at("biased")(env);
  const auto re = plare::evaluate_scripted(expert, env, 20, 3);
  const auto rb = plare::evaluate_scripted(biased, env, 20, 3);
  CHECK(re.success_rate == 1.0);
  CHECK(rb.success_rate < re.success_rate);
  CHECK(plare::evaluate_scripted(expert, env, 20, 3).mean_return == re.mean_return);  // seeded
  fixture f;
  plare::trainer<float> t(tiny_config(), f.ds, f.pairs);
  const auto rp = plare::evaluate_policy(t.policy(), env, 5, 1);
  CHECK(rp.episodes == 5);
  CHECK(rp.success.size() == 5);

  // parallel evaluation (issue 17): the same episodes as the serial run, bit for bit, for any
  // number of environments, and an environment's exception reaches the caller
  const auto serial = plare::evaluate_policy(t.policy(), env, 30, 9);
  for (int threads : {1, 2, 3}) {
    CAPTURE(threads);
    const auto par = plare::evaluate_policy_parallel(
        t.policy(), [&] { return task.make_environment({}); }, 30, 9, threads);
    CHECK(par.success == serial.success);
    CHECK(par.mean_return == serial.mean_return);  // summed in episode order: exact
    CHECK(par.success_rate == serial.success_rate);
  }
  // environments that have run other episodes before give the same result too
  std::vector<plare::any_environment> used;
  for (int i = 0; i < 2; ++i) used.push_back(task.make_environment({}));
  (void)plare::evaluate_policy(t.policy(), used[1], 7, 123);
  const auto reused =
      plare::evaluate_policy_parallel(t.policy(), std::span<plare::any_environment>(used), 30, 9);
  CHECK(reused.mean_return == serial.mean_return);
  CHECK(reused.success == serial.success);
  // a throwing environment's error reaching the caller: tests/eval/parallel_eval_test.cpp
  CHECK_THROWS_AS(
      plare::evaluate_policy_parallel(t.policy(), std::span<plare::any_environment>(), 3, 1),
      plare::config_error);

  // two seeds, window 2: smoothed (0.5, 1.5, 2.5) and (1.5, 2.5, 1.5); mean (1, 2, 2): max 2 at 1
  const auto r = plare::cpl_report({{0, 1, 2, 3}, {1, 2, 3, 0}}, 2);
  CHECK(r.mean_curve == std::vector<double>{1.0, 2.0, 2.0});
  CHECK(r.argmax == 1);
  CHECK(r.max_mean == doctest::Approx(2.0));
  CHECK(r.std_at_max == doctest::Approx(0.5));
  CHECK_THROWS_AS(plare::cpl_report({{0, 1, 2}}, 8), plare::config_error);
}

TEST_CASE("defaults are PLARE's, and the default schedule's warm-up reaches the base rate") {
  const plare::train_config c;
  CHECK(c.batch == 96);
  CHECK(c.lr == 1e-4);
  CHECK(c.steps == 500000);
  CHECK(c.bc_steps == 200000);
  CHECK(c.warmup_steps == 10000);
  CHECK(c.warmup_finishes());
  CHECK_NOTHROW(c.validate_schedule());
  CHECK(plare::paper::dropout("drawer-open") == 0.4);
  CHECK(plare::paper::dropout("plate-slide") == 0.4);
  CHECK(plare::paper::dropout("sweep-into") == 0.25);
  CHECK(plare::paper::dropout("door-open") == 0.25);
  fixture f;
  auto small = c;
  small.hidden = {8};
  small.batch = 8;
  const plare::trainer<float> t(small, f.ds, f.pairs);
  // the last warm-up update is at step bc + warmup - 1; every later one runs at the base rate
  CHECK(t.learning_rate_at(c.bc_steps + c.warmup_steps - 2) < c.lr);
  CHECK(t.learning_rate_at(c.bc_steps + c.warmup_steps - 1) == doctest::Approx(c.lr));
  CHECK(t.learning_rate_at(c.steps - 1) == doctest::Approx(c.lr));
}

TEST_CASE("a schedule whose warm-up cannot finish is refused with its numbers; scaling fixes it") {
  plare::train_config c;
  c.steps = 5000;  // 200000 BC steps + 10000 warm-up steps do not fit
  CHECK_FALSE(c.warmup_finishes());
  CHECK_NOTHROW(c.validate());  // a trainer may run in pieces; plare train checks the schedule
  try {
    c.validate_schedule();
    FAIL("accepted");
  } catch (const plare::usage_error& e) {
    CHECK(e.option() == "warmup_steps");
    const std::string what = e.what();
    CHECK(what.find("210000") != std::string::npos);
    CHECK(what.find("5000 updates") != std::string::npos);
  }
  c.scale_schedule(5000);  // PLARE's proportions: 40% BC, 2% warm-up
  CHECK(c.bc_steps == 2000);
  CHECK(c.warmup_steps == 100);
  CHECK(c.warmup_finishes());
  CHECK_NOTHROW(c.validate_schedule());
  // BC alone and CPL without a BC phase have no warm-up to finish
  plare::train_config b;
  b.steps = 10;
  b.algo = plare::algorithm::bc;
  CHECK_NOTHROW(b.validate_schedule());
  b.algo = plare::algorithm::cpl;
  b.bc_steps = 0;
  CHECK_NOTHROW(b.validate_schedule());
}

TEST_CASE("evaluation points draw fresh start states; the same run seed repeats them") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  auto env = reg.find("point-mass").make_environment({});
  // the first observation of each of 25 episodes at an evaluation point
  auto starts = [&](std::uint64_t run_seed, std::uint64_t step) {
    const std::uint64_t seed = plare::evaluation_seed(run_seed, step);
    std::vector<double> v;
    for (std::uint64_t e = 0; e < 25; ++e) {
      plare::rng g = plare::rng::stream(seed, e);
      env.reset(g);
      const auto o = env.observation();
      v.insert(v.end(), o.data(), o.data() + o.size());
    }
    return v;
  };
  const auto p0 = starts(1, 0), p1 = starts(1, 5000), p2 = starts(1, 10000);
  CHECK(p0 != p1);
  CHECK(p1 != p2);
  CHECK(p0 != p2);
  CHECK(starts(1, 5000) == p1);  // rerun with the same seed: the same states
  CHECK(starts(2, 5000) != p1);  // another run seed: other states
  // no two of the 8 points of a window share a start state
  std::vector<double> firsts;
  for (std::uint64_t j = 0; j < 8; ++j) firsts.push_back(starts(1, 5000 * j).front());
  std::sort(firsts.begin(), firsts.end());
  CHECK(std::adjacent_find(firsts.begin(), firsts.end()) == firsts.end());
}
