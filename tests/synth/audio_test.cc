// The synth's impact sounds (synth/audio.cc): an impact starts at its arrival time.
#include "libavd/synth/audio.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

namespace avd::synth {
namespace {

TEST(Audio, ImpactStartsExactlyAtItsArrival) {
  for (const MaterialSpec& m : Materials()) {
    for (double t_arrival : {0.1000001, 0.1234567, 0.25001}) {
      std::vector<float> out(48000, 0.0f);
      ImpactParams p;
      p.material = &m;
      p.range_m = 10;
      p.t_arrival_s = t_arrival;
      AddImpact(p, 48000, 0.0, &out);
      size_t first = 0;
      while (first < out.size() && out[first] == 0.0f) ++first;
      EXPECT_EQ(first, static_cast<size_t>(std::ceil(t_arrival * 48000)))
          << m.name << " " << t_arrival;
      float peak = 0;
      for (float v : out) peak = std::max(peak, std::abs(v));
      EXPECT_NEAR(peak, ImpactPeak(p), 1e-6);
    }
  }
}

// audio.modal_attack_contacts: the modal sound rises over k contact durations (raised cosine),
// still from its arrival, and reaches the same peak; its first millisecond is quieter than the
// plain sound's.
TEST(Audio, ModalAttackRisesOverTheContactDurations) {
  const MaterialSpec& foam = MaterialByName("foam");  // 3 ms contact: a 9 ms rise at k = 3
  ImpactParams p;
  p.material = &foam;
  p.range_m = 5;
  p.t_arrival_s = 0.1000003;
  p.air_absorption = false;
  std::vector<float> plain(48000, 0.0f), slow(48000, 0.0f);
  AddImpact(p, 48000, 0.0, &plain);
  p.attack_contacts = 3;
  AddImpact(p, 48000, 0.0, &slow);
  const auto i0 = static_cast<size_t>(std::ceil(p.t_arrival_s * 48000));
  EXPECT_EQ(slow[i0 - 1], 0.0f);
  float peak_plain = 0, peak_slow = 0;
  double early_plain = 0, early_slow = 0;
  for (size_t i = 0; i < plain.size(); ++i) {
    peak_plain = std::max(peak_plain, std::abs(plain[i]));
    peak_slow = std::max(peak_slow, std::abs(slow[i]));
    if (i >= i0 && i < i0 + 48) {  // the first millisecond
      early_plain += plain[i] * plain[i];
      early_slow += slow[i] * slow[i];
    }
  }
  EXPECT_NEAR(peak_slow, peak_plain, 1e-6);  // both at the level of that range
  EXPECT_LT(early_slow, 0.2 * early_plain);  // sin^2 of at most pi/18 rad: under 3 %
}

}  // namespace
}  // namespace avd::synth
