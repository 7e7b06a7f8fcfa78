// SPDX-License-Identifier: MIT
// Parallel evaluation (eval/evaluate.hpp, issue 17) under ThreadSanitizer (issue 22): the
// threads share the policy (its `act` is const and called concurrently), the episode counter,
// the outcome vector and the first-error slot; each steps only its own environment. In the
// normal suite the same checks pin the result to the serial run's, bit for bit.
#include <doctest/doctest.h>

#include <vector>

#include "plare/env/point_mass.hpp"
#include "plare/eval/evaluate.hpp"
#include "plare/nn/mlp_policy.hpp"
#if PLARE_TEST_HAS_MUJOCO
#include "plare/mujoco/tasks.hpp"
#endif

namespace {

template <class Scalar>
plare::mlp_policy<Scalar> random_policy(const plare::any_environment& env, std::uint64_t seed) {
  plare::mlp_config c;
  c.observation_dim = env.observation_dim();
  c.action_dim = env.action_dim();
  c.hidden = {32, 32};
  plare::rng g(seed);
  return plare::mlp_policy<Scalar>(c, g);
}

/// Serial and parallel runs of the same episodes agree exactly, for `threads` environments.
template <class Scalar>
void check_parallel_matches_serial(const plare::task_info& task, plare::index episodes,
                                   std::uint64_t seed) {
  auto env = task.make_environment({});
  const auto policy = random_policy<Scalar>(env, 7);
  const auto serial = plare::evaluate_policy(policy, env, episodes, seed);
  REQUIRE(serial.episodes == episodes);
  for (int threads : {2, 3}) {
    CAPTURE(threads);
    const auto par = plare::evaluate_policy_parallel(
        policy, [&] { return task.make_environment({}); }, episodes, seed, threads);
    CHECK(par.episodes == episodes);
    CHECK(par.success == serial.success);
    CHECK(par.mean_return == serial.mean_return);  // summed in episode order: exact
  }
}

/// An environment that throws at its n-th step (counted over all its episodes).
struct throwing_env {
  plare::any_environment inner;
  int throw_at = 0;
  int steps = 0;
  using environment_concept = plare::environment_tag;
  plare::index observation_dim() const { return inner.observation_dim(); }
  plare::index action_dim() const { return inner.action_dim(); }
  plare::index max_episode_steps() const { return inner.max_episode_steps(); }
  const plare::vector<double>& reset(plare::rng& g) { return inner.reset(g); }
  const plare::vector<double>& observation() const { return inner.observation(); }
  plare::step_result step(plare::const_vector_ref<double> a) {
    if (++steps == throw_at) throw plare::data_error("env.json", "state", "broken on purpose");
    return inner.step(a);
  }
};

}  // namespace

TEST_CASE("parallel evaluation on the point mass: float and double policies, 2 and 3 threads") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  check_parallel_matches_serial<float>(task, 24, 5);
  check_parallel_matches_serial<double>(task, 24, 5);
}

TEST_CASE("parallel evaluation: every thread's environment throws; one error reaches the caller") {
  plare::task_registry reg;
  plare::register_point_mass(reg);
  const auto& task = reg.find("point-mass");
  auto env = task.make_environment({});
  const auto policy = random_policy<float>(env, 3);
  // both environments throw (at different steps), so the two threads race for the error slot
  int made = 0;
  CHECK_THROWS_WITH_AS(plare::evaluate_policy_parallel(
                           policy,
                           [&] {
                             return throwing_env{task.make_environment({}), 30 + 7 * made++, 0};
                           },
                           40, 11, 2),
                       doctest::Contains("broken on purpose"), plare::data_error);
  CHECK(made == 2);
}

#if PLARE_TEST_HAS_MUJOCO
TEST_CASE("parallel evaluation on drawer-open (MuJoCo): two threads, two models, same episodes") {
  plare::task_registry reg;
  plare::mujoco::register_tasks(reg);
  auto task = reg.find("drawer-open");
  // short episodes: the check is about the threads, and TSan runs the physics 5-15x slower
  const auto make = task.make_environment;
  task.make_environment = [make](const plare::task_options&) { return make({60}); };
  check_parallel_matches_serial<float>(task, 6, 2);
}
#endif
