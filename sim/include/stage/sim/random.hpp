// Portable seeded random numbers for the simulator (docs/simulator.md
// "stage_sim": determinism for a seed on every standard library). The raw
// 64-bit draws of std::mt19937_64 are specified by the standard; the
// std::*_distribution adaptors are not, so uniform and Gaussian values are
// derived here from the raw draws. Real-time safe (no allocation).
#pragma once

#include <cmath>
#include <cstdint>
#include <numbers>
#include <random>

namespace stage::sim {

class SimRng {
 public:
  explicit SimRng(std::uint64_t seed) noexcept : engine_(seed) {}

  /// Raw 64-bit draw.
  std::uint64_t next_u64() noexcept { return engine_(); }
  /// Uniform in [0, 1): the top 53 bits of one draw.
  double uniform01() noexcept {
    return static_cast<double>(engine_() >> 11U) * (1.0 / 9007199254740992.0);
  }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) noexcept { return lo + (hi - lo) * uniform01(); }
  /// Integer uniform in [lo, hi] (inclusive); modulo bias < span / 2^64.
  std::int64_t uniform_int(std::int64_t lo, std::int64_t hi) noexcept {
    if (hi <= lo) return lo;
    const std::uint64_t span = static_cast<std::uint64_t>(hi - lo) + 1U;
    return lo + static_cast<std::int64_t>(engine_() % span);
  }
  /// True with probability p.
  bool bernoulli(double p) noexcept { return uniform01() < p; }
  /// Standard normal by Box-Muller (one value per call, two draws).
  double gaussian() noexcept {
    const double u1 = 1.0 - uniform01();  // (0, 1]
    const double u2 = uniform01();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
  }

 private:
  std::mt19937_64 engine_;
};

}  // namespace stage::sim
