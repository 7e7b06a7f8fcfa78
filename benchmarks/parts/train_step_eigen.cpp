// SPDX-License-Identifier: MIT
// The Eigen-only step of bench_train_step_bench, linked into the same binary as the backend's
// (train_step_bench.cpp): with no PLARE_GEMM_CBLAS here, every plare name of this unit is in
// the ABI namespace without `_blas` (config.hpp), so both steps run in one process, under the
// same load, and their steps/s compare directly.
#undef PLARE_GEMM_CBLAS
#undef PLARE_GEMM_OPENBLAS
#undef PLARE_GEMM_ONEDNN
#include "train_step_common.hpp"

namespace {

void BM_train_step_paper_eigen(benchmark::State& state) { train_step_paper(state); }
BENCHMARK(BM_train_step_paper_eigen)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_gemm_best_eigen(benchmark::State& state) { gemm_tiled(state); }

/// bf16 without oneDNN: the emulated path (operands widened to float), its ratio to the
/// Eigen-only float step above.
void BM_train_step_paper_bf16_eigen(benchmark::State& state) {
  train_step_paper(state, plare::compute_precision::bf16);
}
BENCHMARK(BM_train_step_paper_bf16_eigen)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_gemm_best_eigen)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
