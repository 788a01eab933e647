// Helpers of the pipeline tests: the audio rate, noise from the suite's own generator, impacts.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "libavd/synth/audio.h"
#include "libavd/synth/catalogue.h"
#include "libavd/synth/rng.h"

namespace avd::pipeline::test_helpers {

inline constexpr int kRate = 48000;
// The buried hits' peak over the noise RMS (at 1.5 some onsets land 1 ms early or 8 ms late).
inline constexpr double kWeakPeakRatio = 1.7;

// Gaussian noise from the suite's own generator: std::normal_distribution differs across
// standard libraries, and these tests compare numbers.
inline std::vector<float> Noise(size_t n, double rms, uint32_t seed) {
  synth::Rng g(seed);
  std::vector<float> x(n);
  for (float& v : x) v = static_cast<float>(g.Normal(0.0, rms));
  return x;
}

inline synth::ImpactParams Impact(const char* material, double t_arrival_s, double range_m) {
  synth::ImpactParams p;
  p.material = &synth::MaterialByName(material);
  p.t_arrival_s = t_arrival_s;
  p.range_m = range_m;
  p.impact_speed_m_s = 3.0;
  return p;
}

}  // namespace avd::pipeline::test_helpers
