#include "libavd/cli/build_command.h"

#include <CLI/CLI.hpp>
#include <iostream>
#include <tuple>

#include "libavd/cli/parse.h"
#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/version.h"
#include "libavd/pipeline/segment.h"
#include "libavd/pipeline/stream.h"

namespace avd::cli {
namespace {
constexpr const char* kComponent = "avd-build";

void PrintReport(const dataset::BuildReport& r, bool as_json, std::ostream& out) {
  if (as_json) {
    out << r.ToJson().dump() << "\n";
    return;
  }
  char secs[32];
  std::snprintf(secs, sizeof(secs), "%.1f", r.seconds);
  if (r.shard) {
    out << "avd-build: shard of " << r.sequences << " sequences in " << secs << " s -> "
        << r.out.string() << "\n";
  } else {
    out << "avd-build: " << r.sequences << " sequences (train " << r.train << ", val " << r.val
        << ", test " << r.test << "), " << r.events - r.estimated_events << " truth events, ";
    if (r.estimated_events > 0) out << r.estimated_events << " estimated by the pipeline, ";
    out << r.reused << " from the cache, in " << secs << " s -> " << r.out.string() << "\n";
  }
  for (const dataset::Rejected& x : r.rejected)
    out << "rejected: " << x.path << ": " << x.reason << "\n";
}
}  // namespace

void AddBuildOptions(CLI::App& app, BuildCommandOptions* o) {
  app.add_option("--session", o->sessions, "Raw session folder (repeatable)");
  app.add_option("--out", o->out, "Dataset folder to write (replaced whole at the end)");
  app.add_option("--config", o->config, "build.json (schemas/build-config.schema.json)");
  app.add_flag("--strict", o->build.strict, "Stop at the first rejected clip (exit 1)");
  app.add_option("--jobs", o->build.jobs, "Clips processed at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  app.add_option("--shard", o->shard,
                 "Build slice K of N (1-based) into --out; join with `avd-build merge`");
  app.add_option("--split-by", o->split_by,
                 "Group the split by sequence (default), object or session")
      ->check(CLI::IsMember({"sequence", "object", "session"}));
  app.add_option("--cache", o->cache, "Cache of decoded clips (default: <out>.cache)");
  app.add_flag("--no-cache", o->no_cache, "Decode every clip again");
  app.add_flag("--json", o->json, "Print a JSON report");
  app.add_flag_callback(
      "--config-schema",
      [] {
        std::cout << dataset::BuildOptionTable().Schema().dump(2) << "\n";
        throw CLI::Success();
      },
      "Print the build.json schema (every knob, its range, doc and default) and exit");
  app.footer(
      "Writes DATASET/{train,val,test}.h5 and DATASET/dataset.json (docs/dataset.md). Exit codes: "
      "0 ok,\n"
      "1 failure, 2 usage, 3 some clips rejected (listed in dataset.json).\n\n"
      "Examples:\n"
      "  avd-build --session day1 --session day2 --out avd\n"
      "  avd-build --session day1 --out part1 --shard 1/2 && avd-build --session day1 --out part2 "
      "--shard 2/2\n"
      "  avd-build merge part1 part2 --out avd\n");
  o->merge = app.add_subcommand("merge", "Join shard folders into one dataset");
  o->merge->add_option("shards", o->merge_shards, "Shard folders")->required();
  o->merge->add_option("--out", o->merge_out, "Dataset folder to write")->required();
  o->merge->add_flag("--json", o->json, "Print a JSON report");
}

// The pipeline's segmentation of a recording's object (pipeline/segment.h) as the build's
// labeller for clips without truth masks: uncalibrated (the build knows no t_hw), so each
// sound is looked for over the whole window a range of 0.5-80 m allows.
dataset::ObjectLabeller PipelineLabeller() {
  dataset::ObjectLabeller l;
  l.name = "pipeline";
  l.version = "segment-1 " + VersionString();
  l.label = [](const dataset::LabelInput& in) {
    pipeline::Sequence seq;
    seq.frames = in.frames;  // headers: the pixels are shared
    seq.pts_s = in.pts_s;
    seq.audio = in.audio;
    seq.audio_rate = in.audio_rate;
    seq.audio_t0_s = in.audio_t0_s;
    seq.temperature_c = in.temperature_c;
    seq.device = in.device;
    seq.material = in.material;
    const pipeline::Segmentation s =
        pipeline::SegmentObject(seq, pipeline::Calibration{}, {}, in.range_m);
    dataset::ObjectLabels out;
    out.masks = s.masks;
    out.dropped_events = s.dropped_events;
    for (size_t k = 0; k < s.events.size(); ++k) {
      const pipeline::Event& p = s.events[k];
      dataset::EventRecord e;
      e.event = static_cast<int>(k);
      e.t_video_s = p.t_video_s;
      e.t_audio_s = p.t_audio_s;
      e.frame_e = p.frame_e;
      e.frame_s = p.frame_s;
      e.bbox = p.bbox;
      out.events.push_back(e);
    }
    return out;
  };
  return l;
}

// The pipeline's stream planner (pipeline/stream.h) as the build's cutter of long recordings
// that list no takes: from the soundtrack alone, uncalibrated (the build knows no t_hw), the
// frames in which each candidate sound's sight can lie, with the fall before and the bounce
// after; windows that overlap merged up to kMaxWindowS, each with kLeadS more before.
dataset::RecordingCutter PipelineCutter() {
  // A throw's bounces together (they last a second or two): the labeller follows the object
  // over the whole of it, and the build holds a window's frames only while it labels them.
  constexpr double kMaxWindowS = 4.0;
  // The fall from the top of a toss (up to 0.46 s) and background before it, for the labeller.
  constexpr double kLeadS = 0.6;
  dataset::RecordingCutter c;
  c.name = "stream-windows";
  c.version = VersionString();
  c.cut = [](const std::filesystem::path& clip, double temperature_c) {
    pipeline::Sequence like;
    like.temperature_c = temperature_c;
    pipeline::StreamOptions so;
    so.max_window_s = kMaxWindowS;
    std::vector<std::pair<double, double>> out;
    for (const pipeline::StreamWindow& w : pipeline::PlanRecordingWindows(
             clip.string(), pipeline::PipelineOptions{}, pipeline::Calibration{}, like, so))
      out.emplace_back(w.video_from_s - kLeadS, w.video_to_s);
    return out;
  };
  return c;
}

int RunBuild(BuildCommandOptions& o, std::ostream& out) {
  if (o.merge && o.merge->parsed()) {
    std::vector<std::filesystem::path> shards(o.merge_shards.begin(), o.merge_shards.end());
    const dataset::BuildReport r = dataset::MergeShards(shards, o.merge_out);
    PrintReport(r, o.json, out);
    return r.ExitCode();
  }
  if (o.sessions.empty())
    throw Error(kComponent, "at least one --session DIR is needed", ErrorKind::kUsage);
  if (o.out.empty()) throw Error(kComponent, "--out DATASET is required", ErrorKind::kUsage);
  dataset::BuildOptions b = o.build;
  b.labeller = PipelineLabeller();
  b.cutter = PipelineCutter();
  if (!o.config.empty()) {
    dataset::ApplyBuildConfig(ReadConfigFile(o.config), &b);
    b.also_read.push_back(o.config);
  }
  b.sessions.assign(o.sessions.begin(), o.sessions.end());
  b.out = o.out;
  if (!o.split_by.empty()) b.split.by = dataset::ParseSplitBy(o.split_by);
  if (!o.cache.empty()) b.cache_dir = o.cache;
  b.use_cache = !o.no_cache;
  if (!o.shard.empty()) {
    std::tie(b.shard_index, b.shard_count) = ParseShard(o.shard, kComponent);
  }
  const dataset::BuildReport r = dataset::Build(b);
  PrintReport(r, o.json, out);
  return r.ExitCode();
}

}  // namespace avd::cli
