// SPDX-License-Identifier: MIT
/// @file nn/bf16.hpp
/// @brief bfloat16 for the mixed-precision training step (issue 17): conversions and the
///        product c (float) = op(a) op(b) of bf16 operands with float accumulation.
///
/// bf16 is float's upper half: 8 exponent bits, 7 mantissa bits (a relative rounding step of
/// 2^-8). `mlp_policy<float>` with `compute_precision::bf16` keeps its parameters, gradients and
/// Adam state in float (the master copy) and rounds to bf16 only what the products read: the
/// weights once per forward pass, the activations and backward signals tile by tile.
///
/// Where the products run:
/// - `PLARE_GEMM_ONEDNN` on a CPU with AVX512-BF16 (oneDNN reports avx512_core_bf16 or
///   better): oneDNN 2.6's matmul primitive, bf16 in, f32 out (its brgemm kernels on the
///   step's shapes, 430-440 GFLOP/s on one Zen 5 core against about 210 for float; measured in
///   benchmarks/README.md, "bf16").
/// - anywhere else: the operands widened back to float (exact: every bf16 is a float) and the
///   float product of nn/gemm.hpp. The same numbers up to the order of the sums, slower than
///   plain float training (the widening); `bf16_hardware()` says which path runs.
///
/// The primitives (one per shape and layout) live in a cache per thread, with their memory
/// objects and a scratchpad owned here (`scratchpad_mode::user`), so concurrent tiles on
/// different threads share nothing and a step with stable shapes allocates nothing.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#if defined(__AVX512BF16__) && defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <algorithm>
#if defined(PLARE_GEMM_ONEDNN)
#include <oneapi/dnnl/dnnl.hpp>
#endif

#include "plare/core/blas.hpp"
#include "plare/core/error.hpp"
#include "plare/core/parallel.hpp"
#include "plare/core/types.hpp"
#include "plare/nn/gemm.hpp"

PLARE_BEGIN_NAMESPACE

/// The arithmetic of the training step's matrix products: float throughout, or bf16 operands
/// with float accumulation and float master weights (mixed precision).
enum class compute_precision { fp32, bf16 };

inline const char* to_string(compute_precision p) noexcept {
  return p == compute_precision::bf16 ? "bf16" : "fp32";
}

/// "fp32" or "bf16".
/// @throws usage_error naming `what` otherwise.
inline compute_precision parse_precision(const std::string& text, const char* what = "precision") {
  if (text == "fp32") return compute_precision::fp32;
  if (text == "bf16") return compute_precision::bf16;
  throw usage_error(what, "is \"" + text + "\", expected fp32 or bf16");
}

namespace detail {

/// One bf16 number: the upper 16 bits of a float.
using bf16 = std::uint16_t;

/// float -> bf16, rounding to nearest, ties to even (NaN stays a quiet NaN).
inline bf16 to_bf16(float f) noexcept {
  std::uint32_t u = std::bit_cast<std::uint32_t>(f);
  if ((u & 0x7fffffffu) > 0x7f800000u) return static_cast<bf16>((u >> 16) | 0x40u);
  u += 0x7fffu + ((u >> 16) & 1u);
  return static_cast<bf16>(u >> 16);
}
inline float from_bf16(bf16 b) noexcept {
  return std::bit_cast<float>(static_cast<std::uint32_t>(b) << 16);
}

/// out[i] = bf16(in[i]) for i < n. With AVX512-BF16 compiled in, the CPU's conversion
/// (`vcvtneps2bf16`: nearest-even too, but input denormals read as zero); else the loop above,
/// which the compiler vectorises.
inline void to_bf16(const float* in, bf16* out, index n) noexcept {
#if defined(__AVX512BF16__) && defined(__AVX512F__) && defined(__AVX512BW__) && \
    defined(__AVX512VL__)
  for (index i = 0; i < n; i += 16) {
    // the last block masked: no scalar tail
    const auto left = static_cast<unsigned>(std::min<index>(16, n - i));
    const auto mask = static_cast<__mmask16>(left == 16 ? 0xffffu : (1u << left) - 1u);
    const __m256bh h = _mm512_cvtneps_pbh(_mm512_maskz_loadu_ps(mask, in + i));
    __m256i bits;
    std::memcpy(&bits, &h, sizeof bits);
    _mm256_mask_storeu_epi16(out + i, mask, bits);
  }
#else
  for (index i = 0; i < n; ++i) out[i] = to_bf16(in[i]);
#endif
}
inline void from_bf16(const bf16* in, float* out, index n) noexcept {
  for (index i = 0; i < n; ++i) out[i] = from_bf16(in[i]);
}

#if defined(PLARE_GEMM_ONEDNN)
/// Whether oneDNN runs bf16 products on this CPU's own instructions.
inline bool onednn_bf16() {
  static const bool yes = [] {
    const auto isa = static_cast<unsigned>(dnnl_get_effective_cpu_isa());
    const auto want = static_cast<unsigned>(dnnl_cpu_isa_avx512_core_bf16);
    return (isa & want) == want;
  }();
  return yes;
}

/// One matmul primitive per shape and layout, with its memory objects (their pointers set per
/// call) and the scratchpad size it needs.
struct bf16_matmul {
  bool ta, tb;
  index m, n, k, lda, ldb, ldc;
  dnnl::matmul prim;
  dnnl::memory src, wei, dst;
  std::size_t scratch = 0;
  std::string impl;
};

inline dnnl::engine& onednn_engine() {
  static dnnl::engine e(dnnl::engine::kind::cpu, 0);
  return e;
}

/// This thread's primitives, stream and scratchpad (a per-thread cache: no lock, and the
/// threads of plare's parallel regions are long-lived OpenMP workers).
struct bf16_thread_cache {
  std::vector<bf16_matmul> prims;
  dnnl::stream stream{onednn_engine()};
  std::vector<unsigned char> scratch;
  dnnl::memory scratch_mem;
  std::size_t scratch_bound = 0;  ///< scratch_mem's size (0: none made yet)
};
inline bf16_thread_cache& bf16_cache() {
  static thread_local bf16_thread_cache c;
  return c;
}

/// The primitive for column-major c (m x n) = op(a) op(b), made on first use. oneDNN's matmul
/// is dst = src x weights in row-major terms, so this is row-major c^T (n x m, leading
/// dimension ldc) = op(b)^T op(a)^T: src op(b)^T (n x k), weights op(a)^T (k x m), each with
/// the strides its storage gives (a transposed operand is a transposed stride pair).
inline bf16_matmul& bf16_primitive(bool ta, bool tb, index m, index n, index k, index lda,
                                   index ldb, index ldc) {
  auto& cache = bf16_cache();
  for (auto& p : cache.prims)
    if (p.ta == ta && p.tb == tb && p.m == m && p.n == n && p.k == k && p.lda == lda &&
        p.ldb == ldb && p.ldc == ldc)
      return p;
  using dims = dnnl::memory::dims;
  using dt = dnnl::memory::data_type;
  const dnnl::memory::desc src({n, k}, dt::bf16, tb ? dims{1, ldb} : dims{ldb, 1});
  const dnnl::memory::desc wei({k, m}, dt::bf16, ta ? dims{1, lda} : dims{lda, 1});
  const dnnl::memory::desc dst({n, m}, dt::f32, dims{ldc, 1});
  dnnl::primitive_attr attr;
  attr.set_scratchpad_mode(dnnl::scratchpad_mode::user);
  const dnnl::matmul::primitive_desc pd(dnnl::matmul::desc(src, wei, dst), attr, onednn_engine());
  auto& e = onednn_engine();
  bf16_matmul p{ta,
                tb,
                m,
                n,
                k,
                lda,
                ldb,
                ldc,
                dnnl::matmul(pd),
                dnnl::memory(src, e, DNNL_MEMORY_NONE),
                dnnl::memory(wei, e, DNNL_MEMORY_NONE),
                dnnl::memory(dst, e, DNNL_MEMORY_NONE),
                pd.scratchpad_desc().get_size(),
                pd.impl_info_str()};
  cache.prims.push_back(std::move(p));
  return cache.prims.back();
}
#endif

/// Widened copies for the emulated path, per thread (grown, never shrunk).
inline std::vector<float>& bf16_widen_buffer(int which) {
  static thread_local std::vector<float> buf[2];
  return buf[which];
}

/// Column-major c (m x n, float, overwritten) = op(a) op(b) with bf16 a and b, float sums.
/// `a` is m x k (k x m stored when `ta`), `b` k x n (n x k stored when `tb`); strides as BLAS's.
inline void gemm_bf16(bool ta, bool tb, index m, index n, index k, const bf16* a, index lda,
                      const bf16* b, index ldb, float* c, index ldc) {
  if (m == 0 || n == 0) return;
  if (k == 0) {
    for (index j = 0; j < n; ++j)
      for (index r = 0; r < m; ++r) c[j * ldc + r] = 0.0f;
    return;
  }
#if defined(PLARE_GEMM_ONEDNN)
  if (onednn_bf16()) {
    const blas_thread_scope scope(blas_serial_call() ? 1 : thread_count());
    auto& cache = bf16_cache();
    bf16_matmul& p = bf16_primitive(ta, tb, m, n, k, lda, ldb, ldc);
    if (p.scratch > cache.scratch_bound) {
      cache.scratch.resize(p.scratch);
      cache.scratch_mem =
          dnnl::memory(dnnl::memory::desc({static_cast<dnnl::memory::dim>(p.scratch)},
                                          dnnl::memory::data_type::u8, dnnl::memory::dims{1}),
                       onednn_engine(), cache.scratch.data());
      cache.scratch_bound = p.scratch;
    }
    p.src.set_data_handle(const_cast<bf16*>(b));
    p.wei.set_data_handle(const_cast<bf16*>(a));
    p.dst.set_data_handle(c);
    if (cache.scratch_bound > 0)
      p.prim.execute(cache.stream, {{DNNL_ARG_SRC, p.src},
                                    {DNNL_ARG_WEIGHTS, p.wei},
                                    {DNNL_ARG_DST, p.dst},
                                    {DNNL_ARG_SCRATCHPAD, cache.scratch_mem}});
    else
      p.prim.execute(cache.stream,
                     {{DNNL_ARG_SRC, p.src}, {DNNL_ARG_WEIGHTS, p.wei}, {DNNL_ARG_DST, p.dst}});
    cache.stream.wait();
    return;
  }
#endif
  // emulated: widen both operands (as stored: rows x cols with their leading dimension) and
  // run the float product
  const index ar = ta ? k : m, ac = ta ? m : k, br = tb ? n : k, bc = tb ? k : n;
  auto& wa = bf16_widen_buffer(0);
  auto& wb = bf16_widen_buffer(1);
  if (wa.size() < static_cast<std::size_t>(ar * ac)) wa.resize(static_cast<std::size_t>(ar * ac));
  if (wb.size() < static_cast<std::size_t>(br * bc)) wb.resize(static_cast<std::size_t>(br * bc));
  for (index j = 0; j < ac; ++j) from_bf16(a + j * lda, wa.data() + j * ar, ar);
  for (index j = 0; j < bc; ++j) from_bf16(b + j * ldb, wb.data() + j * br, br);
  const Eigen::Map<const matrix<float>> fa(wa.data(), ar, ac), fb(wb.data(), br, bc);
  Eigen::Map<matrix<float>, 0, Eigen::OuterStride<>> fc(c, m, n, Eigen::OuterStride<>(ldc));
  if (ta)
    gemm_tn(fc, fa, fb);
  else if (tb)
    gemm_nt(fc, fa, fb);
  else
    gemm_nn(fc, fa, fb);
}

}  // namespace detail

/// Whether bf16 products run on the CPU's bf16 instructions (oneDNN with AVX512-BF16) or are
/// emulated (widened to float): for `plare version`, the checkpoint and the benchmarks.
inline bool bf16_hardware() {
#if defined(PLARE_GEMM_ONEDNN)
  return detail::onednn_bf16();
#else
  return false;
#endif
}
/// "onednn (avx512_core_bf16)" or "emulated (...)": where bf16 products run.
inline std::string bf16_backend() {
  if (bf16_hardware()) return "onednn matmul (avx512_core_bf16)";
#if defined(PLARE_GEMM_ONEDNN)
  return "emulated (this CPU has no AVX512-BF16: operands widened to float)";
#else
  return "emulated (built without oneDNN: operands widened to float)";
#endif
}

PLARE_END_NAMESPACE
