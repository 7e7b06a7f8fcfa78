// SPDX-License-Identifier: MIT
/// @file nn/gemm.hpp
/// @brief The matrix products of the training and acting passes, on Eigen (the default: plare
///        stays header-only) or on a CBLAS chosen at compile time (issue 17).
///
/// `gemm_nn(c, a, b)` is c = a b, `gemm_tn` c = a^T b, `gemm_nt` c = a b^T: c is overwritten
/// (beta = 0). Every operand is a column-major Eigen object with unit inner stride (a matrix, a
/// `Map`, a block of either), so a BLAS call takes its pointer and leading dimension as they are.
///
/// Backends (a build defines at most one; CMake's `PLARE_GEMM` sets them for plare's own
/// executables):
/// - none: Eigen's products, `c.noalias() = a * b`.
/// - `PLARE_GEMM_CBLAS`: `cblas_sgemm` / `cblas_dgemm` from `<cblas.h>` (Debian's OpenBLAS or
///   BLIS, their OpenMP builds: inside plare's parallel regions they run on the calling thread,
///   so the two never oversubscribe the cores). Link the library yourself.
/// - `PLARE_GEMM_OPENBLAS` as well: the kernel check below (OpenBLAS only).
///
/// Why a CBLAS at all: on a 2-core AMD EPYC (Zen 5, AVX-512) Eigen's own float GEMM reaches about
/// 280 GFLOP/s on the step's 512 x 512 x 256-column tiles, OpenBLAS's AVX-512 kernels about 370
/// (benchmarks/README.md, "GEMM backends").
///
/// When the BLAS is not used after all: an OpenBLAS may run kernels below the CPU's (the
/// environment can choose them: `OPENBLAS_CORETYPE=Haswell` was set on the machine measured,
/// and gave 190 GFLOP/s where its AVX-512 kernels give 370). If this unit is compiled with
/// AVX-512 and OpenBLAS's kernels are not AVX-512 ones, Eigen's AVX-512 products (280) are the
/// faster, so the products stay on Eigen and `gemm_backend()` says why. The choice is made once,
/// at the first product, and holds for the process.
///
/// Inline bodies differ by backend, so config.hpp puts the backend in the ABI tag: a unit built
/// with `PLARE_GEMM_CBLAS` and one without link side by side (the benchmarks measure both in
/// one binary that way), each with its own `mlp_policy`.
#pragma once

#include <string>
#include <type_traits>

#include "plare/core/parallel.hpp"
#include "plare/core/types.hpp"

#if defined(PLARE_GEMM_CBLAS)
#include <cblas.h>
#ifdef _OPENMP
#include <omp.h>
#endif
#endif

PLARE_BEGIN_NAMESPACE

namespace detail {

#if defined(PLARE_GEMM_CBLAS)
struct gemm_choice {
  bool blas = true;         ///< false: Eigen's products (see the file comment)
  std::string description;  ///< for `gemm_backend()`
};

/// The choice of the file comment, made once.
inline const gemm_choice& gemm_backend_state() {
  static const gemm_choice choice = [] {
#if defined(PLARE_GEMM_OPENBLAS)
    const std::string core = openblas_get_corename();
    const bool avx512_core = core == "SkylakeX" || core == "Cooperlake" ||
                             core == "SapphireRapids" || core == "Zen4" || core == "Zen5";
#if defined(__AVX512F__)
    if (!avx512_core)
      return gemm_choice{false, "eigen (OpenBLAS runs its " + core +
                                    " kernels here, not AVX-512 ones: Eigen's AVX-512 products "
                                    "are faster; unset OPENBLAS_CORETYPE to use OpenBLAS)"};
#endif
    (void)avx512_core;
    return gemm_choice{true, "openblas (" + core + " kernels)"};
#else
    return gemm_choice{true, "cblas"};
#endif
  }();
  return choice;
}

/// Keeps a BLAS called outside any parallel region to `thread_count()` threads: an OpenMP
/// build of OpenBLAS or BLIS reads the calling thread's OpenMP thread count (a per-thread
/// setting, restored on exit), while plare's own count is Eigen's.
struct blas_thread_scope {
#ifdef _OPENMP
  int saved = 0;
  bool changed = false;
  explicit blas_thread_scope(int threads) {
    if (!omp_in_parallel() && omp_get_max_threads() != threads) {
      saved = omp_get_max_threads();
      omp_set_num_threads(threads);
      changed = true;
    }
  }
  ~blas_thread_scope() {
    if (changed) omp_set_num_threads(saved);
  }
#else
  explicit blas_thread_scope(int) {}
#endif
  blas_thread_scope(const blas_thread_scope&) = delete;
  blas_thread_scope& operator=(const blas_thread_scope&) = delete;
};

template <class S>
void cblas_gemm(bool ta, bool tb, index m, index n, index k, const S* a, index lda, const S* b,
                index ldb, S* c, index ldc, int threads) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    for (index j = 0; j < n; ++j)
      for (index r = 0; r < m; ++r) c[j * ldc + r] = S(0);
    return;
  }
  const blas_thread_scope scope(threads);
  const auto t_a = ta ? CblasTrans : CblasNoTrans, t_b = tb ? CblasTrans : CblasNoTrans;
  const auto i = [](index v) { return static_cast<int>(v); };
  if constexpr (std::is_same_v<S, float>)
    cblas_sgemm(CblasColMajor, t_a, t_b, i(m), i(n), i(k), 1.0f, a, i(lda), b, i(ldb), 0.0f, c,
                i(ldc));
  else
    cblas_dgemm(CblasColMajor, t_a, t_b, i(m), i(n), i(k), 1.0, a, i(lda), b, i(ldb), 0.0, c,
                i(ldc));
}

template <class X>
constexpr void check_blas_operand() {
  static_assert(!(std::remove_cvref_t<X>::Flags & Eigen::RowMajorBit),
                "plare's GEMM operands are column-major");
}
#endif

}  // namespace detail

/// Where the products run: "eigen", or the BLAS and, for OpenBLAS, its kernels (makes the
/// one-time choice of the file comment). For `plare version` and the benchmarks.
inline std::string gemm_backend() {
#if defined(PLARE_GEMM_CBLAS)
  return detail::gemm_backend_state().description;
#else
  return "eigen";
#endif
}
/// Makes the one-time choice now (see the file comment); a no-op for Eigen.
inline void prepare_gemm_backend() { (void)gemm_backend(); }

namespace detail {

template <class C, class A, class B>
void gemm_nn(C&& c, const A& a, const B& b) {
#if defined(PLARE_GEMM_CBLAS)
  check_blas_operand<A>();
  check_blas_operand<B>();
  check_blas_operand<C>();
  if (!gemm_backend_state().blas) {
    c.noalias() = a * b;
    return;
  }
  cblas_gemm(false, false, c.rows(), c.cols(), a.cols(), a.data(), a.outerStride(), b.data(),
             b.outerStride(), c.data(), c.outerStride(), thread_count());
#else
  c.noalias() = a * b;
#endif
}

template <class C, class A, class B>
void gemm_tn(C&& c, const A& a, const B& b) {
#if defined(PLARE_GEMM_CBLAS)
  check_blas_operand<A>();
  check_blas_operand<B>();
  check_blas_operand<C>();
  if (!gemm_backend_state().blas) {
    c.noalias() = a.transpose() * b;
    return;
  }
  cblas_gemm(true, false, c.rows(), c.cols(), a.rows(), a.data(), a.outerStride(), b.data(),
             b.outerStride(), c.data(), c.outerStride(), thread_count());
#else
  c.noalias() = a.transpose() * b;
#endif
}

template <class C, class A, class B>
void gemm_nt(C&& c, const A& a, const B& b) {
#if defined(PLARE_GEMM_CBLAS)
  check_blas_operand<A>();
  check_blas_operand<B>();
  check_blas_operand<C>();
  if (!gemm_backend_state().blas) {
    c.noalias() = a * b.transpose();
    return;
  }
  cblas_gemm(false, true, c.rows(), c.cols(), a.cols(), a.data(), a.outerStride(), b.data(),
             b.outerStride(), c.data(), c.outerStride(), thread_count());
#else
  c.noalias() = a * b.transpose();
#endif
}

}  // namespace detail

PLARE_END_NAMESPACE
