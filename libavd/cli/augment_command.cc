#include "libavd/cli/augment_command.h"

#include <CLI/CLI.hpp>
#include <iostream>
#include <tuple>

#include "libavd/cli/parse.h"
#include "libavd/core/error.h"

namespace avd::cli {
namespace {
constexpr const char* kComponent = "avd-augment";

void PrintReport(const augment::AugmentReport& r, bool as_json, std::ostream& out) {
  if (as_json) {
    out << r.ToJson().dump() << "\n";
    return;
  }
  int total = 0;
  if (r.shard) {
    for (const auto& [split, n] : r.sequences) total += n;
    out << "avd-augment: shard of " << total << " sequences -> " << r.out.string() << "\n";
    return;
  }
  for (const auto& [split, n] : r.sequences) total += n;
  char line[160];
  std::snprintf(line, sizeof(line), "%d sequences (train %d, val %d, test %d), %d events", total,
                r.sequences.count("train") ? r.sequences.at("train") : 0,
                r.sequences.count("val") ? r.sequences.at("val") : 0,
                r.sequences.count("test") ? r.sequences.at("test") : 0, r.events);
  char speed[96];
  std::snprintf(speed, sizeof(speed), "in %.1f s (%.1f sequences/s), %.1f MB", r.seconds,
                r.seconds > 0 ? total / r.seconds : 0.0, r.bytes / 1e6);
  out << "avd-augment: " << line << ", " << r.dropped_occluded << " dropped as occluded, " << speed
      << " -> " << r.out.string() << "\n";
}
}  // namespace

void AddAugmentOptions(CLI::App& app, AugmentCommandOptions* o) {
  augment::AugmentOptions& a = o->augment;
  app.add_option("--dataset", o->dataset, "Source AVD dataset (avd-build's)");
  app.add_option("--out", o->out, "Augmented dataset folder to write (replaced whole at the end)");
  app.add_option("--count", a.count, "Augmented sequences to make, over the splits")
      ->check(WholeIn(1, 100000000));
  o->knobs.Add(app, augment::AugmentOptionTable().Fields(), augment::AugmentConfigJson(a));
  app.add_option("--events", o->events, "Events per sequence MIN:MAX (default 2:4)");
  app.add_option("--config", o->config,
                 "augment.json with any other knob (schemas/augment-config.schema.json)");
  app.add_option("--jobs", a.jobs, "Sequences made at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  app.add_option("--shard", o->shard,
                 "Make slice K of N (1-based) into --out; join with `avd-augment merge`");
  app.add_flag("--json", o->json, "Print a JSON report");
  app.add_flag_callback(
      "--config-schema",
      [] {
        std::cout << augment::AugmentOptionTable().Schema().dump(2) << "\n";
        throw CLI::Success();
      },
      "Print the augment.json schema (every knob, its range, doc and default) and exit");
  app.footer(
      "Writes OUT/{train,val,test}.h5 and OUT/dataset.json (docs/augment.md); sources and bases\n"
      "always come from the same split. Exit codes: 0 ok, 1 failure, 2 usage.\n\n"
      "Examples:\n"
      "  avd-augment --dataset avd --out avd-aug --count 1000 --seed 1\n"
      "  avd-augment --dataset avd --out avd-aug --count 200 --events 2:3 --store full\n"
      "  avd-augment --dataset avd --out part1 --count 1000 --shard 1/2 (and 2/2 into part2)\n"
      "  avd-augment merge part1 part2 --out avd-aug    # the bytes of the unsharded run\n"
      "  avd-augment pairs --dataset avd-aug --out pairs --per-sequence 40\n");
  o->merge = app.add_subcommand("merge", "Join shard folders into one augmented dataset");
  o->merge->add_option("shards", o->merge_shards, "Shard folders")->required();
  o->merge->add_option("--out", o->merge_out, "Dataset folder to write")->required();
  o->merge->add_flag("--json", o->json, "Print a JSON report");
  augment::PairsOptions& p = o->pairs;
  o->pairs_cmd = app.add_subcommand(
      "pairs", "Cut the 66.7 ms audio + 20-frame positive/negative event pairs (an index table)");
  // Not ->required(): `pairs merge` has neither (PairsOptions::Check says what is missing).
  o->pairs_cmd->add_option("--dataset", o->pairs_dataset,
                           "AVD dataset (avd-build's or avd-augment's); required");
  o->pairs_cmd->add_option("--out", o->pairs_out,
                           "Pairs folder to write (pairs.h5, pairs.json); required");
  o->pairs_cmd->add_option("--per-sequence", p.per_sequence, "Pairs per sequence (default 40)")
      ->check(WholeIn(1, 100000));
  o->pairs_cmd->add_option("--neg-ratio", p.neg_ratio, "Negatives per positive (default 1.0)")
      ->check(RealIn(0, 1000));
  o->pairs_cmd
      ->add_option("--hard-share", p.hard_share,
                   "Share of the negatives that are hard (default 0.5)")
      ->check(RealIn(0, 1));
  o->pairs_cmd->add_option("--frames", p.frames, "Frames per pair (default 20)")
      ->check(WholeIn(1, 1000));
  o->pairs_cmd
      ->add_option("--frame-step", p.frame_step,
                   "Spacing of a pair's frames (default 1: consecutive)")
      ->check(WholeIn(1, 1000));
  o->pairs_cmd->add_option("--seed", p.seed, "Seed of the draws (default 0)");
  o->pairs_cmd->add_flag("--materialize", p.materialize,
                         "Also write the cut frames, masks and audio, one pair per chunk");
  o->pairs_cmd->add_option(
      "--shard", o->pairs_shard,
      "Cut the pairs of every N-th sequence, slice K of N (1-based), into --out; join with "
      "`avd-augment pairs merge`");
  o->pairs_cmd->add_flag("--json", o->json, "Print a JSON report");
  o->pairs_cmd->footer(
      "Examples:\n"
      "  avd-augment pairs --dataset avd-aug --out pairs --per-sequence 40\n"
      "  avd-augment pairs --dataset avd-aug --out p1 --shard 1/2 (and 2/2 into p2)\n"
      "  avd-augment pairs merge p1 p2 --out pairs   # the bytes of the unsharded run\n");
  o->pairs_merge = o->pairs_cmd->add_subcommand("merge", "Join pairs shard folders into one");
  o->pairs_merge->add_option("shards", o->merge_shards, "Shard folders")->required();
  o->pairs_merge->add_option("--out", o->merge_out, "Pairs folder to write")->required();
  o->pairs_merge->add_flag("--json", o->json, "Print a JSON report");
}

int RunAugment(AugmentCommandOptions& o, std::ostream& out) {
  if (o.pairs_cmd && o.pairs_cmd->parsed()) {
    augment::PairsReport r;
    if (o.pairs_merge->parsed()) {
      const std::vector<std::filesystem::path> shards(o.merge_shards.begin(), o.merge_shards.end());
      r = augment::MergePairsShards(shards, o.merge_out);
    } else {
      augment::PairsOptions p = o.pairs;
      p.dataset = o.pairs_dataset;
      p.out = o.pairs_out;
      if (!o.pairs_shard.empty())
        std::tie(p.shard_index, p.shard_count) = ParseShard(o.pairs_shard, kComponent);
      r = augment::MakePairs(p);
    }
    if (o.json) {
      out << r.ToJson().dump() << "\n";
    } else if (r.shard) {
      out << "avd-augment pairs: shard of " << r.pairs << " pairs -> " << r.out.string() << "\n";
    } else {
      char secs[48];
      std::snprintf(secs, sizeof(secs), "%.1f s", r.seconds);
      out << "avd-augment pairs: " << r.pairs << " pairs";
      for (const auto& [split, kinds] : r.counts) {
        out << "; " << split;
        for (const auto& [kind, n] : kinds) out << " " << kind << " " << n;
      }
      out << ", in " << secs << " -> " << r.out.string() << "\n";
    }
    return 0;
  }
  if (o.merge && o.merge->parsed()) {
    const std::vector<std::filesystem::path> shards(o.merge_shards.begin(), o.merge_shards.end());
    PrintReport(augment::MergeAugmentShards(shards, o.merge_out), o.json, out);
    return 0;
  }
  if (o.dataset.empty())
    throw Error(kComponent, "--dataset DATASET is required", ErrorKind::kUsage);
  if (o.out.empty()) throw Error(kComponent, "--out DATASET is required", ErrorKind::kUsage);
  if (o.augment.count < 1)
    throw Error(kComponent, "--count N (augmented sequences to make) is required",
                ErrorKind::kUsage);
  augment::AugmentOptions a = o.augment;
  if (!o.config.empty()) {
    augment::ApplyAugmentConfig(ReadConfigFile(o.config), &a);
    a.also_read.push_back(o.config);
  }
  augment::ApplyAugmentConfig(o.knobs.Overrides(), &a);
  if (!o.events.empty()) {
    const auto [lo, hi] =
        ParseWholePair(o.events, ':', kComponent, "--events", "MIN:MAX, e.g. 2:4");
    if (lo < 2 || hi < lo || hi > 64) {
      throw Error(kComponent, StrCat("--events '", o.events, "': needs 2 <= MIN <= MAX <= 64"),
                  ErrorKind::kUsage);
    }
    a.events_min = static_cast<int>(lo);
    a.events_max = static_cast<int>(hi);
  }
  a.dataset = o.dataset;
  a.out = o.out;
  if (!o.shard.empty()) {
    std::tie(a.shard_index, a.shard_count) = ParseShard(o.shard, kComponent);
  }
  const augment::AugmentReport r = augment::Augment(a);
  PrintReport(r, o.json, out);
  return 0;
}

}  // namespace avd::cli
