// SPDX-License-Identifier: MIT
/// @file core/blas.hpp
/// @brief The CBLAS side of nn/gemm.hpp (issue 17): which library runs the products, the
///        calls themselves, and how many threads a call outside plare's regions may use. Empty
///        unless `PLARE_GEMM_CBLAS` is defined. Here rather than in nn/ because
///        core/parallel.hpp asks it whether Eigen's products still need keeping single-threaded.
#pragma once

#include <string>
#include <type_traits>

#include "plare/core/types.hpp"

#if defined(PLARE_GEMM_ONEDNN) && !defined(PLARE_GEMM_CBLAS)
#error "PLARE_GEMM_ONEDNN runs the float products only: define PLARE_GEMM_CBLAS too (double)"
#endif
#if defined(PLARE_GEMM_CBLAS)
#include <cblas.h>
#ifdef _OPENMP
#include <omp.h>
#endif
#endif
#if defined(PLARE_GEMM_ONEDNN)
#include <oneapi/dnnl/dnnl.h>
#endif

PLARE_BEGIN_NAMESPACE

namespace detail {

#if defined(PLARE_GEMM_CBLAS)
struct gemm_choice {
  bool blas = true;         ///< false: every product on Eigen (see nn/gemm.hpp's file comment)
  bool onednn = false;      ///< float products on oneDNN's sgemm, double ones on the CBLAS
  std::string description;  ///< for `gemm_backend()`
};

/// The choice of nn/gemm.hpp's file comment, made once.
inline const gemm_choice& gemm_backend_state() {
  static const gemm_choice choice = [] {
    gemm_choice c;
#if defined(PLARE_GEMM_OPENBLAS)
    const std::string core = openblas_get_corename();
    c.description = "openblas (" + core + " kernels)";
#if defined(__AVX512F__)
    if (core != "SkylakeX" && core != "Cooperlake" && core != "SapphireRapids" && core != "Zen4" &&
        core != "Zen5") {
      c.blas = false;
      c.description = "eigen (OpenBLAS runs its " + core +
                      " kernels here, not AVX-512 ones: Eigen's AVX-512 products are faster; "
                      "unset OPENBLAS_CORETYPE to use OpenBLAS)";
    }
#endif
#else
    c.description = "cblas";
#endif
#if defined(PLARE_GEMM_ONEDNN)
    c.onednn = true;
    c.description = "onednn (float; double on " + c.description + ")";
#endif
    return c;
  }();
  return choice;
}

/// Keeps a BLAS called outside any parallel region to `thread_count()` threads: an OpenMP
/// build of OpenBLAS, BLIS or oneDNN reads the calling thread's OpenMP thread count (a
/// per-thread setting, restored on exit), while plare's own count is Eigen's.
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

/// Set while core/parallel.hpp's serial path runs a loop body without a parallel region: a
/// BLAS call inside it uses one thread.
inline bool& blas_serial_call() noexcept {
  static thread_local bool serial = false;
  return serial;
}
struct blas_serial_scope {
  bool saved;
  blas_serial_scope() noexcept : saved(blas_serial_call()) { blas_serial_call() = true; }
  ~blas_serial_scope() { blas_serial_call() = saved; }
  blas_serial_scope(const blas_serial_scope&) = delete;
  blas_serial_scope& operator=(const blas_serial_scope&) = delete;
};

/// Whether every matrix product (float and double) runs on a library: then core/parallel.hpp's
/// serial path needs no region to keep Eigen's GEMM single-threaded (what stays on Eigen, one
/// column, is a matrix-vector product, which Eigen never threads).
inline bool blas_in_use() { return gemm_backend_state().blas; }

/// Whether oneDNN runs a float product of this output shape. oneDNN's sgemm allocates on each
/// call of a matrix-vector shape (`act` on one observation must allocate nothing:
/// tests/perf/act_alloc_test.cpp), so those go to the CBLAS (or Eigen).
inline bool onednn_runs(index m, index n) {
  return gemm_backend_state().onednn && m >= 32 && n >= 32;
}

/// Whether a product of scalar S and output m x n runs on a library (false: the caller uses
/// Eigen). One column (`act` on one observation) stays on Eigen's matrix-vector product, which
/// is faster there: 11.0 us per paper-shape `act` against 13.3 us on OpenBLAS
/// (benchmarks/README.md).
template <class S>
bool library_runs(index m, index n) {
  if (n == 1) return false;
  return gemm_backend_state().blas || (std::is_same_v<S, float> && onednn_runs(m, n));
}

/// Column-major c (m x n) = op(a) op(b), beta 0, on the library that runs scalar S.
template <class S>
void library_gemm(bool ta, bool tb, index m, index n, index k, const S* a, index lda, const S* b,
                  index ldb, S* c, index ldc, int threads) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    for (index j = 0; j < n; ++j)
      for (index r = 0; r < m; ++r) c[j * ldc + r] = S(0);
    return;
  }
  const blas_thread_scope scope(blas_serial_call() ? 1 : threads);
#if defined(PLARE_GEMM_ONEDNN)
  if constexpr (std::is_same_v<S, float>) {
    if (onednn_runs(m, n)) {
      // row-major: column-major C = op(A) op(B) is row-major C^T = op(B)^T op(A)^T, the same
      // memory read with the operands swapped
      (void)dnnl_sgemm(tb ? 'T' : 'N', ta ? 'T' : 'N', n, m, k, 1.0f, b, ldb, a, lda, 0.0f, c, ldc);
      return;
    }
  }
#endif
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

PLARE_END_NAMESPACE
