// SPDX-License-Identifier: MIT
// The paper-shape CPL training step against the GEMM roof of the same machine (issue 4).
//
// Shapes (algorithm.md A and B): 96 pairs x 64 steps = 12288 columns of 35-dim observations,
// MLP 35-512-512-4 with dropout 0.25 (Linear -> Dropout -> ReLU, Tanh out), Adam lr 1e-4, float.
// BM_gemm_roof is the dominant layer's product (512x512 times 512x12288) on its own;
// BM_train_step_paper, BM_mlp_forward and BM_mlp_backward run the same product after each timed
// iteration (timer paused: `roof_probe`) and report their achieved GFLOP/s, that interleaved
// roof and their fraction of it as counters, so the fraction is a ratio measured in one run at
// the same moments even when the machine is shared.
//
// Threads: 2 (Eigen::setNbThreads; Eigen's GEMM is parallel when built with -fopenmp, and so are
// plare's element-wise passes). Override with PLARE_BENCH_THREADS.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <vector>

#include <plare/loss/cpl.hpp>
#include <plare/nn/mlp_policy.hpp>
#include <plare/train/trainer.hpp>

namespace {

constexpr plare::index pairs_per_batch = 96, seg_len = 64, obs_dim = 35, act_dim = 4, hidden = 512;
constexpr plare::index columns = 2 * pairs_per_batch * seg_len;  // 12288

int bench_threads() {
  if (const char* s = std::getenv("PLARE_BENCH_THREADS")) return std::max(1, std::atoi(s));
  return 2;
}
void set_threads() { Eigen::setNbThreads(bench_threads()); }

/// FLOPs of one training step of a 35-512-512-4 MLP on N columns: forward (2 N sum in*out),
/// weight gradients (the same), input gradients of every layer but the first.
double step_flops() {
  const double n = static_cast<double>(columns);
  const double fwd = 2 * n * (obs_dim * hidden + hidden * hidden + hidden * act_dim);
  const double dx = 2 * n * (hidden * hidden + hidden * act_dim);
  return 2 * fwd + dx;
}
double forward_flops() {
  return 2.0 * columns * (obs_dim * hidden + hidden * hidden + hidden * act_dim);
}
constexpr double roof_flops = 2.0 * hidden * hidden * columns;

plare::matrix<float> random_matrix(plare::index r, plare::index c, plare::rng& g) {
  plare::matrix<float> m(r, c);
  for (plare::index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(plare::normal(g));
  return m;
}

/// The roof product, run once after every timed iteration with the timer paused: on a shared
/// machine the load drifts within seconds, so the roof is measured at the same moments as the
/// step it is compared with (a roof measured once in setup can be 2x off either way).
struct roof_probe {
  plare::matrix<float> a, b, c;
  double seconds = 0;
  long runs = 0;
  roof_probe() {
    plare::rng g(3);
    a = random_matrix(hidden, hidden, g);
    b = random_matrix(hidden, columns, g);
    c.resize(hidden, columns);
    c.noalias() = a * b;  // touch the pages
  }
  void run(benchmark::State& state) {
    state.PauseTiming();
    const auto t0 = std::chrono::steady_clock::now();
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    ++runs;
    state.ResumeTiming();
  }
  double gflops() const { return roof_flops * static_cast<double>(runs) / seconds * 1e-9; }
};

/// A dataset of 400 episodes of 100 steps (random data: speed does not depend on the values)
/// and 5000 pairs of 64-step segments with random labels.
struct paper_data {
  plare::trajectory_dataset<float> ds{obs_dim, act_dim};
  std::vector<plare::training_pair> pairs;
  paper_data() {
    plare::rng g(7);
    constexpr plare::index episodes = 400, t = 100;
    ds.reserve_steps(episodes * t);
    const plare::matrix<float> no_states(0, t);
    const plare::vector<float> no_rewards = plare::vector<float>::Zero(t);
    const std::vector<std::uint8_t> success(static_cast<std::size_t>(t), 0);
    for (plare::index e = 0; e < episodes; ++e) {
      const plare::matrix<float> o = random_matrix(obs_dim, t, g);
      const plare::matrix<float> a = random_matrix(act_dim, t, g).array().tanh().matrix();
      ds.add_episode(o, a, no_rewards, no_states, success);
    }
    for (int i = 0; i < 5000; ++i) {
      plare::training_pair p;
      const auto start = [&] {
        return static_cast<plare::index>(plare::uniform_index(g, t - seg_len + 1));
      };
      p.pair.first = {static_cast<plare::index>(plare::uniform_index(g, episodes)), start(),
                      seg_len};
      p.pair.second = {static_cast<plare::index>(plare::uniform_index(g, episodes)), start(),
                       seg_len};
      const double u = plare::uniform01(g);
      p.y = u < 0.45 ? 0.0 : u < 0.9 ? 1.0 : 0.5;
      pairs.push_back(p);
    }
  }
};

plare::train_config paper_config() {
  plare::train_config c;
  c.algo = plare::algorithm::cpl;
  c.hidden = {hidden, hidden};
  c.dropout = 0.25;
  c.batch = pairs_per_batch;
  c.lr = 1e-4;
  c.bc_steps = 0;  // CPL phase from the first step (no warm-up switch)
  c.steps = 1 << 30;
  c.seed = 1;
  return c;
}

plare::mlp_policy<float> paper_policy(plare::rng& g) {
  plare::mlp_config m;
  m.observation_dim = obs_dim;
  m.action_dim = act_dim;
  m.hidden = {hidden, hidden};
  m.dropout = 0.25;
  return plare::mlp_policy<float>(m, g);
}

void add_rate_counters(benchmark::State& state, double flops_per_iter, const roof_probe& roof) {
  const double r = roof.gflops();
  const auto its = static_cast<double>(state.iterations());
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops_per_iter * its * 1e-9, benchmark::Counter::kIsRate);
  state.counters["roof_GFLOP/s"] = r;
  // rate / roof: flops / (roof * time)
  state.counters["frac_roof"] =
      benchmark::Counter(flops_per_iter * its * 1e-9 / r, benchmark::Counter::kIsRate);
}

void BM_train_step_paper(benchmark::State& state) {
  set_threads();
  static const paper_data data;
  plare::trainer<float> t(paper_config(), data.ds, data.pairs);
  roof_probe roof;
  t.train_step();  // sizes buffers and Adam's moments
  for (auto _ : state) {
    const plare::step_stats st = t.train_step();
    benchmark::DoNotOptimize(st.loss);
    roof.run(state);
  }
  add_rate_counters(state, step_flops(), roof);
  state.counters["steps/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_train_step_paper)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_gemm_roof(benchmark::State& state) {
  set_threads();
  plare::rng g(3);
  const plare::matrix<float> a = random_matrix(hidden, hidden, g),
                             b = random_matrix(hidden, columns, g);
  plare::matrix<float> c(hidden, columns);
  for (auto _ : state) {
    c.noalias() = a * b;
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(
      roof_flops * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_gemm_roof)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_cpl_loss(benchmark::State& state) {
  plare::rng g(4);
  const plare::matrix<float> logp = -random_matrix(seg_len, 2 * pairs_per_batch, g).cwiseAbs();
  std::vector<float> y(pairs_per_batch), w(pairs_per_batch, 1.0f);
  for (auto& v : y) v = plare::uniform01(g) < 0.5 ? 0.0f : 1.0f;
  plare::matrix<float> d(seg_len, 2 * pairs_per_batch);
  const plare::cpl_loss loss(plare::cpl_options{});
  for (auto _ : state) {
    benchmark::DoNotOptimize(loss.value_and_gradient(logp, y, w, d));
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * 2 * pairs_per_batch * seg_len);
}
BENCHMARK(BM_cpl_loss)->Unit(benchmark::kMicrosecond);

void BM_mlp_forward(benchmark::State& state) {
  set_threads();
  plare::rng g(5);
  plare::mlp_policy<float> p = paper_policy(g);
  const plare::matrix<float> x = random_matrix(obs_dim, columns, g);
  plare::rng d(6);
  p.forward_train(x, d);
  roof_probe roof;
  for (auto _ : state) {
    benchmark::DoNotOptimize(p.forward_train(x, d).data());
    roof.run(state);
  }
  add_rate_counters(state, forward_flops(), roof);
}
BENCHMARK(BM_mlp_forward)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_mlp_backward(benchmark::State& state) {
  set_threads();
  plare::rng g(5);
  plare::mlp_policy<float> p = paper_policy(g);
  const plare::matrix<float> x = random_matrix(obs_dim, columns, g);
  const plare::matrix<float> dy = random_matrix(act_dim, columns, g) * 1e-3f;
  std::vector<float> grad(static_cast<std::size_t>(p.parameter_count()));
  plare::rng d(6);
  p.forward_train(x, d);
  roof_probe roof;
  for (auto _ : state) {
    p.backward(dy, grad);
    benchmark::DoNotOptimize(grad.data());
    roof.run(state);
  }
  add_rate_counters(state, step_flops() - forward_flops(), roof);
}
BENCHMARK(BM_mlp_backward)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_policy_act(benchmark::State& state) {
  set_threads();
  plare::rng g(5);
  const plare::mlp_policy<float> p = paper_policy(g);
  const plare::matrix<float> x = random_matrix(obs_dim, 1, g);
  plare::matrix<float> a(act_dim, 1);
  for (auto _ : state) {
    p.act(x, a);
    benchmark::DoNotOptimize(a.data());
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_policy_act)->Unit(benchmark::kMicrosecond);

/// cpp-style 4.8's sweep: forward and backward at batch sizes 1, 64, 256, float and double.
template <class S>
void BM_mlp_forward_batch(benchmark::State& state) {
  set_threads();
  plare::rng g(5);
  plare::mlp_config m;
  m.observation_dim = obs_dim;
  m.action_dim = act_dim;
  m.hidden = {hidden, hidden};
  m.dropout = 0.25;
  plare::mlp_policy<S> p(m, g);
  const plare::matrix<S> x = random_matrix(obs_dim, state.range(0), g).template cast<S>();
  plare::rng d(6);
  for (auto _ : state) benchmark::DoNotOptimize(p.forward_train(x, d).data());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK_TEMPLATE(BM_mlp_forward_batch, float)->Arg(1)->Arg(64)->Arg(256);
BENCHMARK_TEMPLATE(BM_mlp_forward_batch, double)->Arg(1)->Arg(64)->Arg(256);

template <class S>
void BM_mlp_backward_batch(benchmark::State& state) {
  set_threads();
  plare::rng g(5);
  plare::mlp_config m;
  m.observation_dim = obs_dim;
  m.action_dim = act_dim;
  m.hidden = {hidden, hidden};
  m.dropout = 0.25;
  plare::mlp_policy<S> p(m, g);
  const plare::matrix<S> x = random_matrix(obs_dim, state.range(0), g).template cast<S>();
  const plare::matrix<S> dy = random_matrix(act_dim, state.range(0), g).template cast<S>();
  std::vector<S> grad(static_cast<std::size_t>(p.parameter_count()));
  plare::rng d(6);
  p.forward_train(x, d);
  for (auto _ : state) {
    p.backward(dy, grad);
    benchmark::DoNotOptimize(grad.data());
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK_TEMPLATE(BM_mlp_backward_batch, float)->Arg(1)->Arg(64)->Arg(256);
BENCHMARK_TEMPLATE(BM_mlp_backward_batch, double)->Arg(1)->Arg(64)->Arg(256);

}  // namespace
