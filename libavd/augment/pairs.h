// The event pairs of the event-level model (paper §V, "AVD Dataset"; docs/augment.md, "Pairs"):
// 66.7 ms of audio (3200 samples at 48 kHz) + 20 frames and the object's mask in them, labelled
// positive when the window holds the onset of that object's impact, negative otherwise. Stored as
// an index table (P/pairs.h5:/pairs, a few MB for 400K pairs) that loaders cut from the dataset;
// --materialize also writes the cut arrays.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "libavd/core/output.h"

namespace avd::augment {

struct PairsOptions {
  std::filesystem::path dataset;  // an AVD dataset (avd-build's or avd-augment's)
  std::filesystem::path out;
  int per_sequence = 40;    // pairs per sequence (positives and negatives)
  double neg_ratio = 1.0;   // negatives per positive
  double hard_share = 0.5;  // of the negatives: hard ones (the rest: easy and silent, half each)
  int window_samples = 0;   // 0: 66.7 ms at the dataset's rate (3200 at 48 kHz)
  int frames = 20;          // frames per pair
  int frame_step = 1;       // spacing of the frames (1: consecutive at the clip's rate)
  double impact_s = 0.030;  // an impact is its onset to 30 ms after: never in a negative
  double guard_s = 0.005;   // and a guard band on both sides of it
  double ring_s = 0.4;      // a silent window lies this far past every onset (its ringing)
  double near_s = 0.15;     // a hard negative lies within this of its event's onset
  uint64_t seed = 0;
  bool materialize = false;
  int jobs = 0;
  bool progress = true;
  void Check() const;
};

struct PairsReport {
  std::filesystem::path out;
  int64_t pairs = 0;
  std::map<std::string, std::map<std::string, int64_t>> counts;  // split -> kind -> pairs
  double seconds = 0;
  nlohmann::json ToJson() const;
};

const OutputKind& PairsOutputKind();

PairsReport MakePairs(const PairsOptions& options);

}  // namespace avd::augment
