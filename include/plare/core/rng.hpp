// SPDX-License-Identifier: MIT
/// @file core/rng.hpp
/// @brief plare's random number generator and portable distributions.
///
/// Randomness is always passed in explicitly. The generator is xoshiro256** seeded through
/// splitmix64; the distributions below are written out here rather than taken from <random>,
/// whose std::normal_distribution differs between standard libraries: a seed gives the same
/// numbers bit for bit with GCC, clang and any libstdc++ or libc++. The state is four words, so
/// checkpoints save and restore it exactly.
#pragma once

#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "plare/config.hpp"

PLARE_BEGIN_NAMESPACE

namespace detail {
__extension__ using uint128 = unsigned __int128;  // __extension__ keeps -Wpedantic quiet

/// splitmix64 step: a good 64-bit mixer, used for seeding and for deriving stream seeds.
constexpr std::uint64_t splitmix64(std::uint64_t& x) noexcept {
  std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
}  // namespace detail

/// xoshiro256** generator; models std::uniform_random_bit_generator.
class rng {
 public:
  using result_type = std::uint64_t;
  using state_type = std::array<std::uint64_t, 4>;

  explicit constexpr rng(std::uint64_t seed = 0) noexcept { this->seed(seed); }

  constexpr void seed(std::uint64_t seed) noexcept {
    std::uint64_t x = seed;
    for (auto& w : s_) w = detail::splitmix64(x);
  }

  static constexpr result_type min() noexcept { return 0; }
  static constexpr result_type max() noexcept { return std::numeric_limits<result_type>::max(); }

  constexpr result_type operator()() noexcept {
    const std::uint64_t result = std::rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = std::rotl(s_[3], 45);
    return result;
  }

  /// A generator for sub-stream `stream` of `seed`: independent of the order in which streams
  /// are used, so a labelling run that is stopped and resumed, or runs pairs concurrently,
  /// draws the same numbers for pair k as an unbroken sequential run.
  static constexpr rng stream(std::uint64_t seed, std::uint64_t stream) noexcept {
    std::uint64_t x = seed ^ 0x6A09E667F3BCC909ull;
    std::uint64_t a = detail::splitmix64(x);
    std::uint64_t y = stream + a;
    return rng(detail::splitmix64(y) ^ a);
  }

  constexpr const state_type& state() const noexcept { return s_; }
  constexpr void set_state(const state_type& s) noexcept { s_ = s; }

  friend constexpr bool operator==(const rng&, const rng&) = default;

 private:
  state_type s_{};
};

/// Uniform double in [0, 1) from the top 53 bits.
inline double uniform01(rng& g) noexcept { return static_cast<double>(g() >> 11) * 0x1.0p-53; }

/// Uniform double in [lo, hi).
inline double uniform(rng& g, double lo, double hi) noexcept {
  return lo + (hi - lo) * uniform01(g);
}

/// Uniform integer in [0, n) without modulo bias (Lemire's method), n > 0.
inline std::uint64_t uniform_index(rng& g, std::uint64_t n) noexcept {
  detail::uint128 m = static_cast<detail::uint128>(g()) * n;
  auto low = static_cast<std::uint64_t>(m);
  if (low < n) {
    const std::uint64_t threshold = (0 - n) % n;
    while (low < threshold) {
      m = static_cast<detail::uint128>(g()) * n;
      low = static_cast<std::uint64_t>(m);
    }
  }
  return static_cast<std::uint64_t>(m >> 64);
}

/// Standard normal by Box-Muller (one value per call, nothing cached, so the state is just `g`).
inline double normal(rng& g) noexcept {
  double u1 = uniform01(g);
  while (u1 <= 0.0) u1 = uniform01(g);
  const double u2 = uniform01(g);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586476925 * u2);
}

/// Bernoulli(p).
inline bool bernoulli(rng& g, double p) noexcept { return uniform01(g) < p; }

PLARE_END_NAMESPACE
