// SPDX-License-Identifier: MIT
// The shapes, data and roof of bench_train_step_bench, shared by its two units: the unit built
// with the executables' GEMM backend (train_step_bench.cpp) and the Eigen-only unit
// (parts/train_step_eigen.cpp). Each unit includes this after choosing its backend, so every
// plare name here lives in that unit's ABI namespace (config.hpp): the two steps are different
// functions in one binary and run in the same process, under the same load.
#pragma once

#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <vector>
#ifdef _OPENMP
#include <omp.h>
#endif

#include <plare/core/parallel.hpp>
#include <plare/loss/cpl.hpp>
#include <plare/nn/bf16.hpp>
#include <plare/nn/gemm.hpp>
#include <plare/nn/mlp_policy.hpp>
#include <plare/train/trainer.hpp>

namespace {

constexpr plare::index pairs_per_batch = 96, seg_len = 64, obs_dim = 35, act_dim = 4, hidden = 512;
constexpr plare::index columns = 2 * pairs_per_batch * seg_len;  // 12288

inline int bench_threads() {
  if (const char* s = std::getenv("PLARE_BENCH_THREADS")) return std::max(1, std::atoi(s));
  return 2;
}
/// plare's threads (Eigen's setting) and, for a BLAS called outside plare's regions, OpenMP's.
inline void set_threads(int threads = bench_threads()) {
  Eigen::setNbThreads(threads);
#ifdef _OPENMP
  omp_set_num_threads(threads);
#endif
}

/// FLOPs of one training step of a 35-512-512-4 MLP on N columns: forward (2 N sum in*out),
/// weight gradients (the same), input gradients of every layer but the first.
inline double step_flops() {
  const double n = static_cast<double>(columns);
  const double fwd = 2 * n * (obs_dim * hidden + hidden * hidden + hidden * act_dim);
  const double dx = 2 * n * (hidden * hidden + hidden * act_dim);
  return 2 * fwd + dx;
}
inline double forward_flops() {
  return 2.0 * columns * (obs_dim * hidden + hidden * hidden + hidden * act_dim);
}
constexpr double roof_flops = 2.0 * hidden * hidden * columns;

inline plare::matrix<float> random_matrix(plare::index r, plare::index c, plare::rng& g) {
  plare::matrix<float> m(r, c);
  for (plare::index i = 0; i < m.size(); ++i) m.data()[i] = static_cast<float>(plare::normal(g));
  return m;
}

/// The dominant product as the step computes it: 256-column tiles (`mlp_policy::tile_columns`)
/// handed out to the threads, each one `detail::gemm_nn` of this unit's backend on one thread.
inline void tiled_product(plare::matrix<float>& c, const plare::matrix<float>& a,
                          const plare::matrix<float>& b) {
  constexpr plare::index tile = plare::mlp_policy<float>::tile_columns;
  const plare::index n = b.cols(), tiles = (n + tile - 1) / tile;
  plare::detail::parallel_items(tiles, [&](plare::index t) {
    const plare::index c0 = t * tile, w = std::min(tile, n - c0);
    plare::detail::gemm_nn(c.middleCols(c0, w), a, b.middleCols(c0, w));
  });
}

/// The roof product (the dominant product as the step runs it), run once after every timed
/// iteration with the timer paused: on a shared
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
    tiled_product(c, a, b);  // touch the pages
  }
  void run(benchmark::State& state) {
    state.PauseTiming();
    const auto t0 = std::chrono::steady_clock::now();
    tiled_product(c, a, b);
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

inline plare::train_config paper_config() {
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

inline plare::mlp_policy<float> paper_policy(plare::rng& g) {
  plare::mlp_config m;
  m.observation_dim = obs_dim;
  m.action_dim = act_dim;
  m.hidden = {hidden, hidden};
  m.dropout = 0.25;
  return plare::mlp_policy<float>(m, g);
}

inline void add_rate_counters(benchmark::State& state, double flops_per_iter,
                              const roof_probe& roof) {
  const double r = roof.gflops();
  const auto its = static_cast<double>(state.iterations());
  state.counters["GFLOP/s"] =
      benchmark::Counter(flops_per_iter * its * 1e-9, benchmark::Counter::kIsRate);
  state.counters["roof_GFLOP/s"] = r;
  // rate / roof: flops / (roof * time)
  state.counters["frac_roof"] =
      benchmark::Counter(flops_per_iter * its * 1e-9 / r, benchmark::Counter::kIsRate);
}

/// The whole step (sampling, gather, forward, loss, backward, Adam) at `precision`.
inline void train_step_paper(benchmark::State& state,
                             plare::compute_precision precision = plare::compute_precision::fp32) {
  set_threads();
  static const paper_data data;
  plare::train_config cfg = paper_config();
  cfg.precision = precision;
  plare::trainer<float> t(cfg, data.ds, data.pairs);
  if (precision == plare::compute_precision::bf16)
    state.SetLabel("bf16 products: " + plare::bf16_backend());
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

/// The dominant shape's product `product(c, a, b)` on its own, with its GFLOP/s.
template <class Product>
void gemm_shape(benchmark::State& state, Product&& product) {
  set_threads();
  plare::rng g(3);
  const plare::matrix<float> a = random_matrix(hidden, hidden, g),
                             b = random_matrix(hidden, columns, g);
  plare::matrix<float> c(hidden, columns);
  for (auto _ : state) {
    product(c, a, b);
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(
      roof_flops * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
}

/// The dominant product in bf16 as the bf16 step runs it: 256-column tiles of bf16 operands,
/// float output, each tile one `detail::gemm_bf16` on one thread.
inline void gemm_tiled_bf16(benchmark::State& state) {
  set_threads();
  plare::rng g(3);
  const plare::matrix<float> fa = random_matrix(hidden, hidden, g),
                             fb = random_matrix(hidden, columns, g);
  std::vector<plare::detail::bf16> a(static_cast<std::size_t>(fa.size())),
      b(static_cast<std::size_t>(fb.size()));
  plare::detail::to_bf16(fa.data(), a.data(), fa.size());
  plare::detail::to_bf16(fb.data(), b.data(), fb.size());
  plare::matrix<float> c(hidden, columns);
  constexpr plare::index tile = plare::mlp_policy<float>::tile_columns;
  const plare::index tiles = (columns + tile - 1) / tile;
  for (auto _ : state) {
    plare::detail::parallel_items(tiles, [&](plare::index t) {
      const plare::index c0 = t * tile, w = std::min(tile, columns - c0);
      plare::detail::gemm_bf16(false, false, hidden, w, hidden, a.data(), hidden,
                               b.data() + c0 * hidden, hidden, c.data() + c0 * hidden, hidden);
    });
    benchmark::DoNotOptimize(c.data());
    benchmark::ClobberMemory();
  }
  state.counters["GFLOP/s"] = benchmark::Counter(
      roof_flops * static_cast<double>(state.iterations()) * 1e-9, benchmark::Counter::kIsRate);
  state.SetLabel("bf16 products: " + plare::bf16_backend());
}

/// The step's dominant product on its own (`tiled_product`).
inline void gemm_tiled(benchmark::State& state) {
  gemm_shape(state, tiled_product);
  state.SetLabel(plare::gemm_backend());
}

}  // namespace
