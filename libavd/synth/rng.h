// A deterministic random source whose streams are the same on every platform and compiler
// (std::normal_distribution is not): xoshiro256** seeded through splitmix64.
#pragma once

#include <cmath>
#include <cstdint>

#include "libavd/core/splitmix.h"

namespace avd::synth {

class Rng {
 public:
  explicit Rng(uint64_t seed) {
    uint64_t x = seed;
    for (uint64_t& s : s_) s = SplitMix(&x);
  }

  // An independent stream for part `stream` (clip 3, the lidar, ...) of the same seed.
  Rng Fork(uint64_t stream) const {
    uint64_t x = s_[0] ^ (stream * 0x9E3779B97F4A7C15ULL) ^ (s_[3] << 1);
    return Rng(SplitMix(&x));
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  double Uniform(double a, double b) { return a + (b - a) * Uniform(); }
  int Int(int lo, int hi) {  // inclusive
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }
  bool Bernoulli(double p) { return Uniform() < p; }
  double Normal(double mean = 0.0, double sd = 1.0) {
    // Box-Muller without caching, so every call consumes the same amount of the stream.
    const double u1 = 1.0 - Uniform();  // (0, 1]
    const double u2 = Uniform();
    return mean + sd * std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static uint64_t SplitMix(uint64_t* x) { return SplitMix64(x); }
  uint64_t s_[4] = {};
};

// Smooth value noise in [0, 1] at (x, y) (lattice spacing 1), from a hash of the lattice point:
// a texture needs no table and is the same wherever it is evaluated.
inline double ValueNoise(double x, double y, uint64_t seed) {
  auto hash = [seed](int64_t ix, int64_t iy) {
    uint64_t h = static_cast<uint64_t>(ix) * 0x9E3779B97F4A7C15ULL ^
                 static_cast<uint64_t>(iy) * 0xC2B2AE3D27D4EB4FULL ^ seed;
    h ^= h >> 33;
    h *= 0xFF51AFD7ED558CCDULL;
    h ^= h >> 33;
    h *= 0xC4CEB9FE1A85EC53ULL;
    h ^= h >> 33;
    return static_cast<double>(h >> 11) * 0x1.0p-53;
  };
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<int64_t>(fx), iy = static_cast<int64_t>(fy);
  double tx = x - fx, ty = y - fy;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  const double a = hash(ix, iy), b = hash(ix + 1, iy), c = hash(ix, iy + 1),
               d = hash(ix + 1, iy + 1);
  return (a + (b - a) * tx) + ((c + (d - c) * tx) - (a + (b - a) * tx)) * ty;
}

// Fractal (fBm) value noise: `octaves` layers from wavelength `base_m` halving each time.
inline double Fbm(double x, double y, double base_m, int octaves, uint64_t seed) {
  double sum = 0, amp = 0.5, norm = 0, f = 1.0 / base_m;
  for (int o = 0; o < octaves; ++o) {
    sum += amp * ValueNoise(x * f, y * f, seed + static_cast<uint64_t>(o) * 1013);
    norm += amp;
    amp *= 0.55;
    f *= 2.0;
  }
  return sum / norm;
}

}  // namespace avd::synth
