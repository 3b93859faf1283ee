#pragma once
// Deterministic random numbers of the emulator. Everything random is a pure function of the seed
// and of a key (a frame's time stamp, a velocimeter sample index, ...), so that rendering at a
// given time never depends on what was rendered before.

#include <cmath>
#include <cstdint>

namespace flatsight::sim::detail {

/// SplitMix64 finaliser: a good 64-bit mixing function.
inline std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// Hash of a seed and up to three keys.
inline std::uint64_t hash_keys(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0,
                               std::uint64_t c = 0) {
  return mix64(mix64(mix64(seed ^ mix64(a)) ^ b) ^ (c * 0x632be59bd9b4e019ULL));
}

/// A small sequential generator (SplitMix64) with uniform and normal draws.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(seed) {}
  std::uint64_t next() {
    state_ += 0x9e3779b97f4a7c15ULL;
    std::uint64_t z = state_;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Standard normal (Box-Muller, one value per call; deterministic across platforms with IEEE
  /// libm as far as log/cos are).
  double normal() {
    double u1 = uniform();
    if (u1 < 1e-300) u1 = 1e-300;
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }
  /// Poisson-distributed count with mean `mean` (Knuth for small means, normal beyond 30).
  int poisson(double mean) {
    if (mean <= 0.0) return 0;
    if (mean > 30.0) {
      const double v = mean + std::sqrt(mean) * normal();
      return v < 0.0 ? 0 : static_cast<int>(v + 0.5);
    }
    const double limit = std::exp(-mean);
    double p = 1.0;
    int k = -1;
    do {
      ++k;
      p *= uniform();
    } while (p > limit);
    return k;
  }

 private:
  std::uint64_t state_;
};

}  // namespace flatsight::sim::detail
