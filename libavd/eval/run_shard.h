// avd-eval run --shard K/N and avd-eval merge (issue 15): the pipeline over every N-th sequence
// of a split into a shard folder (its predictions and notes, unscored), and the shards of one run
// joined back into what the unsharded run scores: the same predictions in the same order, so the
// same report (all but its timing).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <vector>

#include "libavd/core/output.h"
#include "libavd/eval/predictions.h"
#include "libavd/eval/runner.h"

namespace avd::eval {

// A shard folder: shard.json (format "avd-eval-shard") beside predictions.jsonl and notes.jsonl.
const OutputKind& RunShardOutputKind();
// The same folder of `avd-eval calibrate --shard` (format "avd-eval-calibrate-shard"): its
// uncalibrated predictions, joined by `avd-eval calibrate merge` into calib.json.
const OutputKind& CalibrateShardOutputKind();

// Writes shard K of N (1-based) of a run into `dir` (new, empty or a previous shard), staged and
// swapped in whole. `run` is everything the report depends on (dataset, split, calibration,
// rates, interpolations, models, scoring options): shards join only with shards of an equal run.
// `timing` names the sequences the shard ran and their places in the whole run's order.
// `kind` is RunShardOutputKind() or CalibrateShardOutputKind(): its format is shard.json's.
void WriteRunShard(const std::filesystem::path& dir, const nlohmann::json& run, int k, int n,
                   const std::vector<Prediction>& predictions, const RunTiming& timing,
                   const OutputKind& kind = RunShardOutputKind());

struct MergedRun {
  nlohmann::json run;                   // the shards' common run
  std::vector<Prediction> predictions;  // in the unsharded run's order
  RunTiming timing;                     // notes in order; seconds, sequences and frames summed
};

// Reads the shard folders of one run: refuses a folder that is not a shard, a shard of another
// run (or shard count), one given twice and a partial set (naming the missing shards).
MergedRun MergeRunShards(const std::vector<std::filesystem::path>& shards,
                         const OutputKind& kind = RunShardOutputKind());

}  // namespace avd::eval
