// The synth's impact sounds (synth/audio.cc): an impact starts at its arrival time.
#include "libavd/synth/audio.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/lidar/lvx.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"
#include "libavd/synth/physics.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"
#include "libavd/synth/sensors.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"
#include "synth/synth_support.h"

namespace avd::synth {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;
using test_helpers::Load;
using test_helpers::Small;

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
