// SPDX-License-Identifier: MIT
/// @file config.hpp
/// @brief Version macros and the versioned inline namespace of plare.
#pragma once

#define PLARE_VERSION_MAJOR 0
#define PLARE_VERSION_MINOR 1
#define PLARE_VERSION_PATCH 0
#define PLARE_VERSION_STRING "0.1.0"

/// The inline namespace carries the version, so objects built against two plare versions fail to
/// link instead of silently mixing layouts (nlohmann-json's lesson), and the settings that change
/// inline bodies: with OpenMP (`_OPENMP`), core/parallel.hpp's loops and the trainer's tiles run
/// in parallel regions, without it serially. Two translation units built one with -fopenmp and
/// one without would otherwise each emit `plare::v0_1::...` inline functions with different
/// bodies, and the linker would keep one of them for both (an ODR violation no tool reports);
/// with the tag they are different functions. (Eigen's own inline code has no such tag: an
/// executable should still keep one setting.)
/// The GEMM backend (nn/gemm.hpp) changes inline bodies too: `_blas` when a CBLAS runs them,
/// `_dnnl` when oneDNN runs the float ones. The tag is the version and the two settings.
#if defined(_OPENMP)
#define PLARE_ABI_OMP _omp
#else
#define PLARE_ABI_OMP
#endif
#if defined(PLARE_GEMM_ONEDNN)
#define PLARE_ABI_GEMM _dnnl
#elif defined(PLARE_GEMM_CBLAS)
#define PLARE_ABI_GEMM _blas
#else
#define PLARE_ABI_GEMM
#endif
#define PLARE_ABI_CAT_(a, b, c) a##b##c
#define PLARE_ABI_CAT(a, b, c) PLARE_ABI_CAT_(a, b, c)
#define PLARE_ABI_NAMESPACE PLARE_ABI_CAT(v0_1, PLARE_ABI_OMP, PLARE_ABI_GEMM)
#define PLARE_BEGIN_NAMESPACE \
  namespace plare {           \
  inline namespace PLARE_ABI_NAMESPACE {
#define PLARE_END_NAMESPACE \
  }                         \
  }
