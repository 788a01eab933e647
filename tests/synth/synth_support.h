// Helpers of the synth tests: a small, fast session and a JSON file read.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>

#include "libavd/core/paths.h"
#include "libavd/synth/session.h"

namespace avd::synth::test_helpers {

// A small, fast session: 320x180, 1.2 s clips, a short lidar scan.
inline SynthOptions Small(const std::filesystem::path& out, int clips, uint64_t seed) {
  SynthOptions o;
  o.out_dir = out;
  o.clips = clips;
  o.seed = seed;
  o.width = 320;
  o.height = 180;
  o.duration_s = 1.2;
  o.preset = "ultrafast";
  o.lidar_scan_s = 0.3;
  o.progress = false;
  return o;
}

// A small long recording (issue 17): 12 s, a throw every 2 s (5 takes at the 4 anchors) 6-14 m
// away, a 600 px lens, the audio clock 30 ppm fast.
inline SynthOptions SmallLongRecording(const std::filesystem::path& out, uint64_t seed) {
  SynthOptions o = Small(out, 1, seed);
  o.duration_s = 12;
  o.events_per_minute = 30;
  o.range_min_m = 6;
  o.range_max_m = 14;
  o.focal_px = 600;
  o.audio_drift_ppm = 30;
  return o;
}

inline nlohmann::json Load(const std::filesystem::path& p) {
  return nlohmann::json::parse(ReadFile(p));
}

}  // namespace avd::synth::test_helpers
