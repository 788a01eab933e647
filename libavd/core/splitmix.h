// SplitMix64 (Steele, Lea and Flood 2014), the one seeding step of the suite: the synth's
// xoshiro streams and the dataset's seeded shuffles start from it, so that what they draw depends
// on the seed only, never on the platform or the standard library.
#pragma once

#include <cstdint>

namespace avd {

// The next output of the SplitMix64 sequence whose state is *state (advanced by one step).
inline uint64_t SplitMix64(uint64_t* state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

// The first output of the sequence started at x: a well-mixed function of x.
inline uint64_t SplitMix64Of(uint64_t x) { return SplitMix64(&x); }

}  // namespace avd
