// SPDX-License-Identifier: MIT
/// @file nn/gemm.hpp
/// @brief The matrix products of the training and acting passes, on Eigen (the default: plare
///        stays header-only) or on a CBLAS chosen at compile time (issue 17).
///
/// `gemm_nn(c, a, b)` is c = a b, `gemm_tn` c = a^T b, `gemm_nt` c = a b^T: c is overwritten
/// (beta = 0). Every operand is a column-major Eigen object with unit inner stride (a matrix, a
/// `Map`, a block of either), so a BLAS call takes its pointer and leading dimension as they are.
///
/// Backends (CMake's `PLARE_GEMM` sets them for plare's own executables):
/// - none: Eigen's products, `c.noalias() = a * b`.
/// - `PLARE_GEMM_CBLAS`: `cblas_sgemm` / `cblas_dgemm` from `<cblas.h>` (Debian's OpenBLAS or
///   BLIS, their OpenMP builds: inside plare's parallel regions they run on the calling thread,
///   so the two never oversubscribe the cores). Link the library yourself.
/// - `PLARE_GEMM_OPENBLAS` as well: the CBLAS is OpenBLAS (the kernel check below).
/// - `PLARE_GEMM_ONEDNN` as well: the float products on oneDNN's `dnnl_sgemm` (libdnnl, its
///   OpenMP build), the double ones on the CBLAS (oneDNN has no double GEMM).
///
/// Why a library at all: on a 2-core AMD EPYC (Zen 5, AVX-512) the step's float products, 512 x
/// 512 times 256-column tiles on two threads, run at about 290 GFLOP/s on Eigen, 370 on
/// OpenBLAS and 400 on oneDNN (benchmarks/README.md, "GEMM backends").
///
/// When the BLAS is not used after all: an OpenBLAS may run kernels below the CPU's (the
/// environment can choose them: `OPENBLAS_CORETYPE=Haswell` was set on the machine measured,
/// and gave 190 GFLOP/s where its AVX-512 kernels give 370). If this unit is compiled with
/// AVX-512 and OpenBLAS's kernels are not AVX-512 ones, Eigen's AVX-512 products (280) are the
/// faster, so the products stay on Eigen and `gemm_backend()` says why. The choice is made once,
/// at the first product, and holds for the process.
///
/// Inline bodies differ by backend, so config.hpp puts the backend in the ABI tag: a unit built
/// with a library and one without link side by side (the benchmarks measure both in
/// one binary that way), each with its own `mlp_policy`.
#pragma once

#include <string>
#include <type_traits>
#include <utility>

#include "plare/core/blas.hpp"
#include "plare/core/parallel.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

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

/// c = op(a) op(b), op transposing where `TA` / `TB`: Eigen's product, or the library's when
/// it runs this scalar and shape (core/blas.hpp).
template <bool TA, bool TB, class C, class A, class B>
void gemm_op(C&& c, const A& a, const B& b) {
  const auto eigen_product = [&] {
    if constexpr (TA)
      c.noalias() = a.transpose() * b;
    else if constexpr (TB)
      c.noalias() = a * b.transpose();
    else
      c.noalias() = a * b;
  };
  static_assert(!(TA && TB), "mlp_policy needs no product of two transposes");
#if defined(PLARE_GEMM_CBLAS)
  check_blas_operand<A>();
  check_blas_operand<B>();
  check_blas_operand<C>();
  if (library_runs<typename std::remove_cvref_t<C>::Scalar>(c.rows(), c.cols())) {
    library_gemm(TA, TB, c.rows(), c.cols(), TA ? a.rows() : a.cols(), a.data(), a.outerStride(),
                 b.data(), b.outerStride(), c.data(), c.outerStride(), thread_count());
    return;
  }
#endif
  eigen_product();
}

template <class C, class A, class B>
void gemm_nn(C&& c, const A& a, const B& b) {
  gemm_op<false, false>(std::forward<C>(c), a, b);
}
template <class C, class A, class B>
void gemm_tn(C&& c, const A& a, const B& b) {
  gemm_op<true, false>(std::forward<C>(c), a, b);
}
template <class C, class A, class B>
void gemm_nt(C&& c, const A& a, const B& b) {
  gemm_op<false, true>(std::forward<C>(c), a, b);
}

}  // namespace detail

PLARE_END_NAMESPACE
