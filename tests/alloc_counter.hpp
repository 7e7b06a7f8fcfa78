// SPDX-License-Identifier: MIT
// Counts heap allocations for the "allocates nothing" tests: every global operator new, and
// every Eigen heap allocation (EIGEN_RUNTIME_NO_MALLOC, reported through our eigen_assert).
// Include it first, before any Eigen header, in exactly one source file of a test executable
// (it replaces the global operator new/delete).
// Replacing the operator new/delete pair with malloc/free is correct; GCC 12 cannot see that the
// pair is replaced together and warns at every inlined std::allocator call.
#pragma once
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"

#include <atomic>
#include <cstdlib>
#include <new>

namespace {
std::atomic<long> eigen_mallocs{0};
std::atomic<long> news{0};
}  // namespace
inline void plare_test_eigen_violation() { ++eigen_mallocs; }

#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x)                       \
  do {                                        \
    if (!(x)) ::plare_test_eigen_violation(); \
  } while (false)

void* operator new(std::size_t n) {
  ++news;
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
