// SPDX-License-Identifier: MIT
/// @file core/build_info.hpp
/// @brief What the running binary was built for and what it runs on: the instruction set the
///        translation unit was compiled for, the CPU, OpenMP and the thread count. A speed number
///        means nothing without these, so `plare version` and every `plare train --json` summary
///        carry them.
#pragma once

#include <Eigen/Core>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "plare/nn/bf16.hpp"
#include "plare/nn/gemm.hpp"
#include "plare/config.hpp"
#include "plare/core/parallel.hpp"

#if defined(__x86_64__) || defined(__i386__)
#include <cpuid.h>
#endif

PLARE_BEGIN_NAMESPACE

struct build_info {
  std::string isa;  ///< widest vector extension compiled in ("avx512f", "avx2", "sse2", "generic")
  std::vector<std::string> features;     ///< the compiled-in extensions that matter for speed
  std::string eigen_simd;                ///< Eigen's own account of the instruction sets in use
  std::string cpu;                       ///< the processor's brand string
  std::vector<std::string> cpu_missing;  ///< compiled-in extensions this CPU lacks (would SIGILL)
  bool openmp = false;                   ///< built with -fopenmp
  int threads = 1;                       ///< threads the training step uses (core/parallel.hpp)
  unsigned hardware_threads = 0;         ///< std::thread::hardware_concurrency()
  std::string gemm;                      ///< where the products run (nn/gemm.hpp)
  std::string bf16;                      ///< where bf16 products run (nn/bf16.hpp)
  std::string compiler;
};

namespace detail {

/// The extensions this translation unit was compiled for, widest last. Built from one array in
/// one step: GCC 12 reports a false -Warray-bounds inside vector<string>::emplace_back's
/// reallocation when this is inlined into a large translation unit (the program's unity TU).
inline std::vector<std::string> compiled_features() {
  static constexpr const char* names[] = {
#ifdef __SSE2__
      "sse2",
#endif
#ifdef __AVX__
      "avx",
#endif
#ifdef __FMA__
      "fma",
#endif
#ifdef __AVX2__
      "avx2",
#endif
#ifdef __AVX512F__
      "avx512f",
#endif
#ifdef __AVX512BW__
      "avx512bw",
#endif
#ifdef __AVX512VL__
      "avx512vl",
#endif
#ifdef __AVX512BF16__
      "avx512bf16",
#endif
#ifdef __ARM_NEON
      "neon",
#endif
      nullptr};  // the end (and an array that is never empty)
  return std::vector<std::string>(std::begin(names), std::end(names) - 1);
}

inline std::string cpu_brand() {
#if defined(__x86_64__) || defined(__i386__)
  unsigned regs[12] = {};
  unsigned max_ext = __get_cpuid_max(0x80000000u, nullptr);
  if (max_ext >= 0x80000004u) {
    for (unsigned i = 0; i < 3; ++i)
      __get_cpuid(0x80000002u + i, &regs[4 * i], &regs[4 * i + 1], &regs[4 * i + 2],
                  &regs[4 * i + 3]);
    std::string s(reinterpret_cast<const char*>(regs), sizeof regs);
    s = s.c_str();
    const auto b = s.find_first_not_of(' ');
    const auto e = s.find_last_not_of(' ');
    if (b != std::string::npos) return s.substr(b, e - b + 1);
  }
#endif
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0 || line.rfind("Model", 0) == 0) {
      const auto colon = line.find(':');
      if (colon != std::string::npos) return line.substr(line.find_first_not_of(" \t", colon + 1));
    }
  return "unknown";
}

/// Whether the CPU running this supports `feature` (x86 only; elsewhere true).
inline bool cpu_supports(const std::string& feature) {
#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
  __builtin_cpu_init();
  if (feature == "sse2") return __builtin_cpu_supports("sse2");
  if (feature == "avx") return __builtin_cpu_supports("avx");
  if (feature == "fma") return __builtin_cpu_supports("fma");
  if (feature == "avx2") return __builtin_cpu_supports("avx2");
  if (feature == "avx512f") return __builtin_cpu_supports("avx512f");
  if (feature == "avx512bw") return __builtin_cpu_supports("avx512bw");
  if (feature == "avx512vl") return __builtin_cpu_supports("avx512vl");
  if (feature == "avx512bf16") {
    unsigned a = 0, b = 0, c = 0, d = 0;
    if (!__get_cpuid_count(7, 1, &a, &b, &c, &d)) return false;
    return (a >> 5) & 1u;  // CPUID.(EAX=7,ECX=1):EAX[bit 5] = AVX512_BF16
  }
#else
  (void)feature;
#endif
  return true;
}

}  // namespace detail

/// The build and machine facts of the calling translation unit's build.
inline build_info current_build() {
  build_info b;
  b.features = detail::compiled_features();
  b.isa = "generic";
  for (const char* widest : {"avx512f", "avx2", "avx", "sse2", "neon"}) {
    bool found = false;
    for (const auto& f : b.features) found = found || f == widest;
    if (found) {
      b.isa = widest;
      break;
    }
  }
  b.eigen_simd = Eigen::SimdInstructionSetsInUse();
  b.cpu = detail::cpu_brand();
  for (const auto& f : b.features)
    if (!detail::cpu_supports(f)) b.cpu_missing.push_back(f);
#ifdef _OPENMP
  b.openmp = true;
#endif
  b.threads = detail::thread_count();
  b.hardware_threads = std::thread::hardware_concurrency();
  b.gemm = gemm_backend();
  b.bf16 = bf16_backend();
#if defined(__clang__)
  b.compiler = "clang " __clang_version__;
#elif defined(__GNUC__)
  b.compiler = "gcc " __VERSION__;
#else
  b.compiler = "unknown";
#endif
  return b;
}

PLARE_END_NAMESPACE
