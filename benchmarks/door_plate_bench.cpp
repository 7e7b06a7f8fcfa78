// SPDX-License-Identifier: MIT
// door-open and plate-slide, as env_bench.cpp measures drawer-open: environment steps/s against
// raw mj_step on the same model, same trajectory, same run (the environment's overhead: the
// action -> mocap/ctrl mapping, mj_kinematics for current positions, the observation, reward
// and success); resets; rendered frames/s (OSMesa, wall time).
#include <benchmark/benchmark.h>

#include <chrono>
#include <plare/mujoco/door_open.hpp>
#include <plare/mujoco/plate_slide.hpp>
#include <vector>

namespace {
using plare::mujoco::door_open_env;
using plare::mujoco::plate_slide_env;

/// One expert episode's actions (with a little noise) from a fixed seed, and its start state.
template <class Env>
struct episode_fixture {
  std::vector<Eigen::Vector4d> actions;
  std::vector<double> start;
  template <class Expert>
  explicit episode_fixture(Expert expert) {
    Env env;
    plare::rng g(5);
    env.reset(g);
    start = env.save_state();
    Eigen::Vector4d a;
    for (int t = 0; t < 250; ++t) {
      expert(env.observation(), a);
      for (int i = 0; i < 4; ++i) a[i] = std::clamp(a[i] + 0.2 * plare::normal(g), -1.0, 1.0);
      actions.push_back(a);
      env.step(a);
    }
  }
};
template <class Env>
const episode_fixture<Env>& fixture();
template <>
const episode_fixture<door_open_env>& fixture() {
  static const episode_fixture<door_open_env> f(plare::mujoco::door_open_expert);
  return f;
}
template <>
const episode_fixture<plate_slide_env>& fixture() {
  static const episode_fixture<plate_slide_env> f(plare::mujoco::plate_slide_expert);
  return f;
}

/// The physics of one environment step without the environment: mocap and ctrl by hand, 5 x
/// mj_step.
template <class Env>
void raw_step(const mjModel* m, mjData* d, const Eigen::Vector4d& a) {
  for (int i = 0; i < 3; ++i)
    d->mocap_pos[i] =
        std::clamp(d->mocap_pos[i] + 0.01 * a[i], Env::hand_low[static_cast<std::size_t>(i)],
                   Env::hand_high[static_cast<std::size_t>(i)]);
  d->ctrl[0] = a[3];
  d->ctrl[1] = -a[3];
  for (int k = 0; k < 5; ++k) mj_step(m, d);
}

/// Environment and raw episodes alternated within one benchmark, so that machine load hits both
/// alike: counters env_steps_per_s, raw_steps_per_s and their ratio.
template <class Env>
void BM_env_vs_raw(benchmark::State& state) {
  const auto& f = fixture<Env>();
  Env env;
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
      raw_step<Env>(m, d.get(), a);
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
BENCHMARK(BM_env_vs_raw<door_open_env>)
    ->Name("BM_door_env_vs_raw")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);
BENCHMARK(BM_env_vs_raw<plate_slide_env>)
    ->Name("BM_plate_env_vs_raw")
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

template <class Env>
void BM_env_reset(benchmark::State& state) {
  Env env;
  plare::rng g(1);
  for (auto _ : state) benchmark::DoNotOptimize(env.reset(g).data());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_env_reset<door_open_env>)->Name("BM_door_env_reset")->Unit(benchmark::kMillisecond);
BENCHMARK(BM_env_reset<plate_slide_env>)->Name("BM_plate_env_reset")->Unit(benchmark::kMillisecond);

template <class Env>
void BM_render(benchmark::State& state) {
  const int size = static_cast<int>(state.range(0));
  Env env;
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
BENCHMARK(BM_render<door_open_env>)
    ->Name("BM_door_render")
    ->Arg(200)
    ->Arg(64)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_render<plate_slide_env>)
    ->Name("BM_plate_render")
    ->Arg(200)
    ->Arg(64)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
}  // namespace
