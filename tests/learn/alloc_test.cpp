// SPDX-License-Identifier: MIT
// A training step with stable shapes allocates nothing: no operator new (std containers,
// strings) and no Eigen heap allocation (EIGEN_RUNTIME_NO_MALLOC, checked by our eigen_assert).
#include "../alloc_counter.hpp"  // first: it sets Eigen macros

#include <doctest/doctest.h>

#include <plare/train/iql.hpp>
#include <plare/train/trainer.hpp>

#include "learn_test_util.hpp"

TEST_CASE("a training step with stable shapes allocates nothing (BC phase, CPL phase, switch)") {
  const auto ds = plare_test::point_mass_data<float>(20, 1);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 40, 8, 2), plare::soft_equal{});
  plare::train_config c;
  c.hidden = {32, 32};
  c.dropout = 0.25;
  c.batch = 8;
  c.steps = 30;
  c.bc_steps = 10;
  c.warmup_steps = 10;
  c.bc_coeff = 0.5;
  c.seed = 1;
  plare::trainer<float> t(c, ds, pairs);
  t.train_step();  // the first step sizes the buffers and Adam's moments
  t.train_step();
  Eigen::internal::set_is_malloc_allowed(false);
  const long new_before = news.load(), eigen_before = eigen_mallocs.load();
  while (!t.done()) {
    // the first CPL step sizes the loss's per-pair scratch, and Adam's moments are reallocated
    // after the reset at the phase switch: three vectors, once
    if (t.step() == c.bc_steps) {
      Eigen::internal::set_is_malloc_allowed(true);
      const long n0 = news.load();
      t.train_step();
      const long n1 = news.load();
      CHECK(n1 - n0 <= 3);
      Eigen::internal::set_is_malloc_allowed(false);
      continue;
    }
    const long n0 = news.load(), e0 = eigen_mallocs.load();
    t.train_step();
    const long n1 = news.load(), e1 = eigen_mallocs.load();  // before doctest's own allocations
    CAPTURE(t.step());
    CHECK(n1 == n0);
    CHECK(e1 == e0);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  CHECK(eigen_mallocs.load() == eigen_before);
  (void)new_before;
}

TEST_CASE("alpha auto: only the choice at the end of BC allocates; the steps around it do not") {
  const auto ds = plare_test::point_mass_data<float>(20, 1);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 40, 8, 2), plare::soft_equal{});
  plare::train_config c;
  c.hidden = {32, 32};
  c.dropout = 0.25;
  c.batch = 8;
  c.steps = 24;
  c.bc_steps = 10;
  c.warmup_steps = 10;
  c.alpha_target = 2.0;
  c.seed = 1;
  plare::trainer<float> t(c, ds, pairs);
  t.train_step();
  t.train_step();
  while (!t.done()) {
    // step bc_steps - 1 ends with the choice (index and score vectors, a fresh loss); step
    // bc_steps sizes the loss's scratch and Adam's moments after the reset
    const bool allowed = t.step() == c.bc_steps - 1 || t.step() == c.bc_steps;
    Eigen::internal::set_is_malloc_allowed(allowed);
    const long n0 = news.load(), e0 = eigen_mallocs.load();
    t.train_step();
    const long n1 = news.load(), e1 = eigen_mallocs.load();
    Eigen::internal::set_is_malloc_allowed(true);
    CAPTURE(t.step());
    if (!allowed) {
      CHECK(n1 == n0);
      CHECK(e1 == e0);
    }
  }
  CHECK(t.alpha_state().chosen);
}

TEST_CASE(
    "RL-VLM-F's updates allocate nothing after the first of each phase (reward model, then IQL)") {
  const auto ds = plare_test::point_mass_data<float>(20, 1);
  const auto pairs =
      plare::make_training_pairs(plare_test::oracle_labels(ds, 40, 8, 2), plare::soft_equal{});
  plare::train_config c;
  c.algo = plare::algorithm::rlvlmf;
  c.hidden = c.reward_hidden = c.critic_hidden = {32, 32};
  c.dropout = 0.25;
  c.batch = 8;
  c.iql_batch = 32;
  c.steps = 30;
  c.reward_steps = 10;
  c.seed = 1;
  auto t = plare::make_iql_trainer<float>(c, ds, pairs);
  while (!t->done()) {
    // the first update of a phase sizes its buffers; the last reward update relabels the
    // transitions (a chunk buffer, once)
    const bool allowed =
        t->step() == 0 || t->step() == c.reward_steps - 1 || t->step() == c.reward_steps;
    Eigen::internal::set_is_malloc_allowed(allowed);
    const long n0 = news.load(), e0 = eigen_mallocs.load();
    t->train_step();
    const long n1 = news.load(), e1 = eigen_mallocs.load();
    Eigen::internal::set_is_malloc_allowed(true);
    CAPTURE(t->step());
    if (!allowed) {
      CHECK(n1 == n0);
      CHECK(e1 == e0);
    }
  }
}
