// SPDX-License-Identifier: MIT
// The paper-shape CPL training step against the GEMM roof of the same machine (issues 4, 17).
//
// Shapes (algorithm.md A and B): 96 pairs x 64 steps = 12288 columns of 35-dim observations,
// MLP 35-512-512-4 with dropout 0.25 (Linear -> Dropout -> ReLU, Tanh out), Adam lr 1e-4, float.
// BM_gemm_best is the dominant layer's product (512x512 times 512x12288) as the step runs it,
// on the executables' GEMM backend (nn/gemm.hpp, CMake's PLARE_GEMM); BM_gemm_openblas a plain
// whole-matrix cblas_sgemm of the same library; BM_gemm_roof Eigen's own whole-matrix GEMM.
// BM_train_step_paper, BM_mlp_forward and BM_mlp_backward run BM_gemm_best's product after each
// timed iteration (timer paused: `roof_probe`) and report their achieved GFLOP/s, that
// interleaved roof and their fraction of it as counters, so the fraction is a ratio measured in
// one run at the same moments even when the machine is shared. The *_eigen benchmarks
// (parts/train_step_eigen.cpp) are the same with Eigen's products, in the same binary.
//
// Threads: 2 (Eigen::setNbThreads; plare's parallel regions use it). Override with
// PLARE_BENCH_THREADS.
#include "parts/train_step_common.hpp"

namespace {

void BM_train_step_paper(benchmark::State& state) { train_step_paper(state); }
BENCHMARK(BM_train_step_paper)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The same step in bf16 mixed precision (issue 17): conversions and the float Adam included.
/// Its label names where the bf16 products run (emulated without AVX512-BF16).
void BM_train_step_paper_bf16(benchmark::State& state) {
  train_step_paper(state, plare::compute_precision::bf16);
}
BENCHMARK(BM_train_step_paper_bf16)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The dominant product in bf16, as the bf16 step runs it.
void BM_gemm_best_bf16(benchmark::State& state) { gemm_tiled_bf16(state); }
BENCHMARK(BM_gemm_best_bf16)->Unit(benchmark::kMillisecond)->UseRealTime();

/// The dominant product as the step runs it, on this unit's backend: the roof of the step.
void BM_gemm_best(benchmark::State& state) { gemm_tiled(state); }
BENCHMARK(BM_gemm_best)->Unit(benchmark::kMillisecond)->UseRealTime();

/// Eigen's own product of the whole matrix, its own 2-thread GEMM (the roof of issue 4).
void BM_gemm_roof(benchmark::State& state) {
  gemm_shape(state, [](auto& c, const auto& a, const auto& b) { c.noalias() = a * b; });
}
BENCHMARK(BM_gemm_roof)->Unit(benchmark::kMillisecond)->UseRealTime();

#if defined(PLARE_GEMM_CBLAS)
/// A plain `cblas_sgemm` of the whole matrix with the library's own threads (outside any
/// parallel region, OMP_NUM_THREADS = the benchmark's threads): what the library gives anyone.
/// Run after the backend's one-time set-up, so with OpenBLAS it uses the kernels plare chose.
void BM_gemm_openblas(benchmark::State& state) {
  plare::prepare_gemm_backend();
  const int n = static_cast<int>(columns), h = static_cast<int>(hidden);
  gemm_shape(state, [&](plare::matrix<float>& c, const plare::matrix<float>& a,
                        const plare::matrix<float>& b) {
    cblas_sgemm(CblasColMajor, CblasNoTrans, CblasNoTrans, h, n, h, 1.0f, a.data(), h, b.data(), h,
                0.0f, c.data(), h);
  });
  state.SetLabel("cblas_sgemm; plare's products: " + plare::gemm_backend());
}
BENCHMARK(BM_gemm_openblas)->Unit(benchmark::kMillisecond)->UseRealTime();
#endif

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

/// The small-batch sweep (issue 17): forward and backward at 1 to 12288 columns, float and
/// double. Second argument: 1 = one thread; 2 = two threads, each loop choosing one or two by
/// its work (the default); 3 = two threads, every split loop split (serial_work_limit 0).
void batch_sweep(benchmark::internal::Benchmark* b) {
  b->ArgsProduct({{1, 64, 256, 1024, 4096, 12288}, {1, 2, 3}})->UseRealTime();
}
/// Sets the sweep's threads and work limit; restores the limit when the benchmark ends.
struct sweep_threads {
  double saved = plare::detail::serial_work_limit().load();
  explicit sweep_threads(const benchmark::State& state) {
    const auto mode = state.range(1);
    set_threads(mode == 1 ? 1 : 2);
    if (mode == 3) plare::detail::serial_work_limit() = 0;
  }
  ~sweep_threads() {
    plare::detail::serial_work_limit() = saved;
    set_threads();
  }
};
/// The sweep's network at scalar S, its training products in bf16 when `bf16` (float only).
template <class S>
plare::mlp_policy<S> sweep_policy(plare::rng& g, bool bf16) {
  plare::mlp_config m;
  m.observation_dim = obs_dim;
  m.action_dim = act_dim;
  m.hidden = {hidden, hidden};
  m.dropout = 0.25;
  if (bf16) m.precision = plare::compute_precision::bf16;
  return plare::mlp_policy<S>(m, g);
}
template <class S, bool BF16 = false>
void BM_mlp_forward_batch(benchmark::State& state) {
  const sweep_threads threads(state);
  plare::rng g(5);
  plare::mlp_policy<S> p = sweep_policy<S>(g, BF16);
  const plare::matrix<S> x = random_matrix(obs_dim, state.range(0), g).template cast<S>();
  plare::rng d(6);
  for (auto _ : state) benchmark::DoNotOptimize(p.forward_train(x, d).data());
  state.SetItemsProcessed(state.iterations() * state.range(0));
}
BENCHMARK_TEMPLATE(BM_mlp_forward_batch, float)->Apply(batch_sweep);
BENCHMARK_TEMPLATE(BM_mlp_forward_batch, double)->Apply(batch_sweep);
BENCHMARK_TEMPLATE(BM_mlp_forward_batch, float, true)->Apply(batch_sweep);  // bf16

template <class S, bool BF16 = false>
void BM_mlp_backward_batch(benchmark::State& state) {
  const sweep_threads threads(state);
  plare::rng g(5);
  plare::mlp_policy<S> p = sweep_policy<S>(g, BF16);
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
BENCHMARK_TEMPLATE(BM_mlp_backward_batch, float)->Apply(batch_sweep);
BENCHMARK_TEMPLATE(BM_mlp_backward_batch, double)->Apply(batch_sweep);
BENCHMARK_TEMPLATE(BM_mlp_backward_batch, float, true)->Apply(batch_sweep);  // bf16

}  // namespace
