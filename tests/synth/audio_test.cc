// The synth's impact sounds (synth/audio.cc): an impact starts at its arrival time.
#include "libavd/synth/audio.h"

#include <gtest/gtest.h>

#include <cmath>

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

}  // namespace
}  // namespace avd::synth
