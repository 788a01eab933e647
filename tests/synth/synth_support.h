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

inline nlohmann::json Load(const std::filesystem::path& p) {
  return nlohmann::json::parse(ReadFile(p));
}

}  // namespace avd::synth::test_helpers
