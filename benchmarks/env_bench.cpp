// SPDX-License-Identifier: MIT
// drawer-open: environment steps/s against raw mj_step on the same model, same trajectory, same
// run (the environment's overhead: the action -> mocap/ctrl mapping, mj_kinematics for current
// positions, the observation, reward and success); rendered frames/s at 200x200 (OSMesa);
// policy evaluation's episodes/s on 1 and 2 threads (issue 17: `evaluate_policy_parallel`).
#include <benchmark/benchmark.h>

#include <chrono>

#include <plare/eval/evaluate.hpp>
#include <plare/mujoco/drawer_open.hpp>
#include <plare/nn/mlp_policy.hpp>
#include <vector>

namespace {
using plare::mujoco::drawer_open_env;

/// One expert episode's actions (with a little noise) from a fixed seed, and its start state.
struct episode_fixture {
  std::vector<Eigen::Vector4d> actions;
  std::vector<double> start;
  episode_fixture() {
    drawer_open_env env;
    plare::rng g(5);
    env.reset(g);
    start = env.save_state();
    Eigen::Vector4d a;
    for (int t = 0; t < 250; ++t) {
      plare::mujoco::drawer_open_expert(env.observation(), a);
      for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.2 * plare::normal(g), -1.0, 1.0);
      actions.push_back(a);
      env.step(a);
    }
  }
};
const episode_fixture& fixture() {
  static const episode_fixture f;
  return f;
}

void BM_env_step(benchmark::State& state) {
  const auto& f = fixture();
  drawer_open_env env;
  env.restore_state(f.start);
  std::size_t t = 0;
  for (auto _ : state) {
    if (t == f.actions.size()) {
      state.PauseTiming();
      env.restore_state(f.start);
      t = 0;
      state.ResumeTiming();
    }
    benchmark::DoNotOptimize(env.step(f.actions[t++]));
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["env_steps_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_env_step)->Unit(benchmark::kMicrosecond);

/// The same physics without the environment: mocap and ctrl written by hand, 5 x mj_step.
void BM_raw_mj_step(benchmark::State& state) {
  const auto& f = fixture();
  drawer_open_env env;  // for its model and a consistent start state
  env.restore_state(f.start);
  const mjModel* m = env.model();
  auto d = plare::mujoco::make_data(m);
  auto load = [&] { mj_copyData(d.get(), m, env.data()); };
  load();
  std::size_t t = 0;
  for (auto _ : state) {
    if (t == f.actions.size()) {
      state.PauseTiming();
      load();
      t = 0;
      state.ResumeTiming();
    }
    const auto& a = f.actions[t++];
    for (int i = 0; i < 3; ++i)
      d->mocap_pos[i] = std::clamp(d->mocap_pos[i] + 0.01 * a[i],
                                   drawer_open_env::hand_low[static_cast<std::size_t>(i)],
                                   drawer_open_env::hand_high[static_cast<std::size_t>(i)]);
    d->ctrl[0] = a[3];
    d->ctrl[1] = -a[3];
    for (int k = 0; k < 5; ++k) mj_step(m, d.get());
    benchmark::DoNotOptimize(d->qpos[0]);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["env_steps_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_raw_mj_step)->Unit(benchmark::kMicrosecond);

/// Environment and raw episodes alternated within one benchmark, so that machine load hits both
/// alike: counters env_steps_per_s, raw_steps_per_s and their ratio (the target is >= 0.9).
void BM_env_vs_raw(benchmark::State& state) {
  const auto& f = fixture();
  drawer_open_env env;
  env.restore_state(f.start);
  const mjModel* m = env.model();
  auto d = plare::mujoco::make_data(m);
  double t_env = 0, t_raw = 0;
  std::int64_t steps = 0;
  using clock = std::chrono::steady_clock;
  for (auto _ : state) {
    env.restore_state(f.start);
    mj_copyData(d.get(), m, env.data());
    const auto t0 = clock::now();
    for (const auto& a : f.actions) benchmark::DoNotOptimize(env.step(a));
    const auto t1 = clock::now();
    for (const auto& a : f.actions) {
      for (int i = 0; i < 3; ++i)
        d->mocap_pos[i] = std::clamp(d->mocap_pos[i] + 0.01 * a[i],
                                     drawer_open_env::hand_low[static_cast<std::size_t>(i)],
                                     drawer_open_env::hand_high[static_cast<std::size_t>(i)]);
      d->ctrl[0] = a[3];
      d->ctrl[1] = -a[3];
      for (int k = 0; k < 5; ++k) mj_step(m, d.get());
      benchmark::DoNotOptimize(d->qpos[0]);
    }
    const auto t2 = clock::now();
    t_env += std::chrono::duration<double>(t1 - t0).count();
    t_raw += std::chrono::duration<double>(t2 - t1).count();
    steps += static_cast<std::int64_t>(f.actions.size());
  }
  state.counters["env_steps_per_s"] = static_cast<double>(steps) / t_env;
  state.counters["raw_steps_per_s"] = static_cast<double>(steps) / t_raw;
  state.counters["env_over_raw"] = t_raw / t_env;
}
BENCHMARK(BM_env_vs_raw)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_env_reset(benchmark::State& state) {
  drawer_open_env env;
  plare::rng g(1);
  for (auto _ : state) benchmark::DoNotOptimize(env.reset(g).data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_env_reset)->Unit(benchmark::kMillisecond);

void BM_render(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  drawer_open_env env;
  plare::rng g(1);
  env.reset(g);
  try {
    env.render(size, size);
  } catch (const plare::error& e) {
    state.SkipWithError(e.what());
    return;
  }
  for (auto _ : state) benchmark::DoNotOptimize(env.render(size, size).pixels.data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
  state.counters["frames_per_s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
// llvmpipe renders on worker threads: wall time is what counts
BENCHMARK(BM_render)->Arg(200)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();
/// `evaluate_policy_parallel` of a paper-shape policy (35-512-512-4, float, evaluation mode) on
/// drawer-open, 8 full episodes per iteration on `range(0)` threads (one environment each, made
/// once outside the timing): the ratio of the two rows is the speed-up; their results are
/// identical (tests/learn/train_test.cpp).
void BM_evaluate(benchmark::State& state) {
  plare::rng g(11);
  plare::mlp_config c;
  c.observation_dim = 35;
  c.action_dim = 4;
  c.hidden = {512, 512};
  const plare::mlp_policy<float> policy(c, g);
  std::vector<drawer_open_env> envs(static_cast<std::size_t>(state.range(0)));
  constexpr plare::index episodes = 8;
  std::uint64_t seed = 0;
  for (auto _ : state) {
    const auto r =
        plare::evaluate_policy_parallel(policy, std::span<drawer_open_env>(envs), episodes, ++seed);
    benchmark::DoNotOptimize(r.mean_return);
  }
  state.counters["episodes/s"] = benchmark::Counter(
      static_cast<double>(state.iterations() * episodes), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_evaluate)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
