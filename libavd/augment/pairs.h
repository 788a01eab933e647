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
#include <vector>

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
  int shard_index = 0;  // 1-based K of --shard K/N: every N-th sequence over the splits; 0 = all
  int shard_count = 0;
  int jobs = 0;
  bool progress = true;
  void Check() const;
};

struct PairsReport {
  std::filesystem::path out;
  int64_t pairs = 0;
  std::map<std::string, std::map<std::string, int64_t>> counts;  // split -> kind -> pairs
  double seconds = 0;
  bool shard = false;  // a shard folder was written (pairs.h5 of its rows, shard.json)
  nlohmann::json ToJson() const;
};

const OutputKind& PairsOutputKind();
// A shard folder of `avd-augment pairs --shard K/N`: pairs.h5 (its sequences' rows, and their cut
// arrays with --materialize) beside shard.json (format "avd-pairs-shard").
const OutputKind& PairsShardOutputKind();

// The pairs folder, or with options.shard_count > 0 the rows of every N-th sequence (in the
// order train, val, test) into a shard folder: each sequence draws from its own stream and reads
// the rest only for the easy negatives' silent audio, so a shard's rows are the run's.
PairsReport MakePairs(const PairsOptions& options);

// Joins the shard folders of one run (all N, each once, of one dataset and options) into the
// pairs folder the unsharded run writes, byte for byte: the rows in the run's order, materialized
// chunks copied as stored. Refuses a partial set naming the missing shards, and a dataset changed
// since the shards were cut.
PairsReport MergePairsShards(const std::vector<std::filesystem::path>& shards,
                             const std::filesystem::path& out, bool progress = true);

}  // namespace avd::augment
