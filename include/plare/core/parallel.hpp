// SPDX-License-Identifier: MIT
/// @file core/parallel.hpp
/// @brief Parallel loops for the training hot path (issue 4): static ranges and dynamic items.
///
/// plare never forces flags on its users: built with `-fopenmp` the loop runs on
/// `Eigen::nbThreads()` threads (set it with `Eigen::setNbThreads` or `OMP_NUM_THREADS`),
/// without it the loop is a plain sequential call. Each thread gets one contiguous range, the
/// same ranges for the same thread count, so results are reproducible for a fixed thread count.
///
/// Why not Eigen's own parallel GEMM: at the training step's shapes its fine-grained spin-wait
/// synchronisation is 5x slower than one thread on a shared (oversubscribed) 2-core machine for
/// the weight-gradient products (K = 12288); one coarse split per call does not have that problem,
/// and Eigen runs single-threaded inside our parallel region.
///
/// Build every translation unit of a program with the same `-fopenmp` setting: these inline
/// functions differ with and without it, and the linker keeps one of the two.
#pragma once

#include <algorithm>
#include <atomic>
#ifdef _OPENMP
#include <omp.h>
#endif

#include "plare/core/blas.hpp"
#include "plare/core/types.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {

/// Threads the hot path uses: Eigen's setting when built with OpenMP, else 1.
inline int thread_count() noexcept {
#ifdef _OPENMP
  return std::max(1, Eigen::nbThreads());
#else
  return 1;
#endif
}

/// Calls `f()` on this thread. Built with OpenMP and more than one thread, outside any parallel
/// region, it runs inside a region whose other threads wait at its end: Eigen then sees that it
/// is inside one and keeps its products single-threaded. Otherwise a one-part loop (one tile,
/// a batch of at most 256 columns) would get Eigen's own parallel GEMM, which heap-allocates its
/// packing blocks on every call (the training step must allocate nothing) and spin-waits (the
/// reason above). `f` must not throw.
template <class F>
void run_serial(F&& f) {
#ifdef _OPENMP
  if (thread_count() > 1 && !omp_in_parallel()) {
#if defined(PLARE_GEMM_CBLAS)
    // the products run on the BLAS, not Eigen: no region needed (waking a thread that then
    // waits costs more than a batch-1 pass), only the BLAS told to use one thread
    if (blas_in_use()) {
      const blas_serial_scope one_thread;
      f();
      return;
    }
#endif
    _Pragma("omp parallel num_threads(2)") {
      if (omp_get_thread_num() == 0) f();
    }
    return;
  }
#endif
  f();
}

/// Cost (multiply-adds times the scalar's bytes) under which a split loop runs on one thread:
/// waking the second thread costs more than it saves there. Measured on the paper-shape
/// network's weight gradients at batch 1 (benchmarks/README.md, "Small batches"): the 512 x 512
/// float one (1.0 M) is faster on one thread (37 us against 59 us per backward pass), the double
/// one (2.1 M) on two (106 us against 128 us). A setting, so the benchmarks can measure the
/// choice against an always-split loop (0).
inline std::atomic<double>& serial_work_limit() noexcept {
  static std::atomic<double> limit{1.5e6};
  return limit;
}

/// Calls `f(begin, end)` on contiguous, near-equal parts of [0, n), one per thread (none empty;
/// one part when the loop's `work`, in multiply-adds times the scalar's bytes, is given and
/// under `serial_work_limit()`). `f` must not throw.
template <class F>
void parallel_ranges(index n, F&& f, double work = -1) {
  const bool small = work >= 0 && work < serial_work_limit().load(std::memory_order_relaxed);
  const int parts =
      small ? 1 : static_cast<int>(std::min<index>(static_cast<index>(thread_count()), n));
  if (parts <= 1) {
    if (n > 0) run_serial([&] { f(index{0}, n); });
    return;
  }
#ifdef _OPENMP
  _Pragma("omp parallel for schedule(static, 1) num_threads(parts)") for (int t = 0; t < parts;
                                                                          ++t) {
    const index b = n * t / parts, e = n * (t + 1) / parts;
    f(b, e);
  }
#else
  f(index{0}, n);
#endif
}

/// Calls `f(i)` for each i in [0, n), items handed out one at a time to whichever thread is
/// free: the items must be independent (then the result does not depend on which thread ran
/// which item), and on a shared machine a descheduled thread does not hold the others up.
/// `f` must not throw.
template <class F>
void parallel_items(index n, F&& f) {
  const int threads = static_cast<int>(std::min<index>(static_cast<index>(thread_count()), n));
  if (threads <= 1) {
    run_serial([&] {
      for (index i = 0; i < n; ++i) f(i);
    });
    return;
  }
#ifdef _OPENMP
  _Pragma("omp parallel for schedule(dynamic, 1) num_threads(threads)") for (index i = 0; i < n;
                                                                             ++i) f(i);
#endif
}

}  // namespace detail

/// The threads plare's training step uses, and `evaluate_policy_parallel` by default: Eigen's
/// thread count (OMP_NUM_THREADS, `Eigen::setNbThreads`) when built with OpenMP, else 1. A
/// program sizing its own per-thread resources (one environment per evaluating thread) asks
/// here rather than repeating the rule.
inline int training_threads() noexcept { return detail::thread_count(); }

PLARE_END_NAMESPACE
