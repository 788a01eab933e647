#include "libavd/cli/eval_command.h"

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <tuple>

#include "libavd/cli/parse.h"
#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/output.h"
#include "libavd/core/paths.h"
#include "libavd/eval/clip_calibration.h"
#include "libavd/eval/report.h"
#include "libavd/eval/run_shard.h"
#include "libavd/eval/runner.h"
#include "libavd/eval/score.h"
#include "libavd/media/video_reader.h"
#include "libavd/pipeline/sequence.h"
#include "libavd/pipeline/stream.h"

namespace avd::cli {
namespace {
eval::ScoreOptions ScoreOpts(const EvalCommandOptions& o) {
  eval::ScoreOptions s;
  s.bins_m = o.bins_m;
  s.bracket_slack_frac = o.bracket_slack_frac;
  return s;
}
}  // namespace

using nlohmann::json;
namespace {
pipeline::Calibration LoadCalibration(const std::string& path) {
  const json j = avd::json::LoadValidated(path, "calibration");
  return pipeline::Calibration::FromJson(j);
}

}  // namespace

namespace {
// The report page's options (index.html and events/*.png beside report.json).
void AddPageOptions(CLI::App* cmd, EvalCommandOptions* o) {
  cmd->add_flag("--no-strips", o->no_strips,
                "Write index.html without the event strips (events/*.png)");
  cmd->add_option("--strip-frames", o->strip_frames,
                  "Frames before and after the contact in a strip (default 4)")
      ->check(WholeIn(1, 32));
}
}  // namespace

void AddEvalOptions(CLI::App& app, EvalCommandOptions* o) {
  app.require_subcommand(1);
  app.footer(
      "Examples:\n"
      "  avd-eval calibrate --dataset avd --split train --out calib.json\n"
      "  avd-eval run --dataset avd --split test --calibration calib.json --fps 30,60,120,240 \\\n"
      "      --interp flow,center,bbox,none --report out/\n"
      "  avd-eval score --dataset avd --split test --predictions mine.jsonl --report out/\n"
      "  avd-eval clip IMG_0042.MOV --calibration calib.json --temperature-c 12 --json\n"
      "  avd-eval run --dataset avd --calibration calib.json --report part1 --shard 1/2 (and 2/2)\n"
      "  avd-eval merge part1 part2 --report out/    # the numbers of the unsharded run\n");
  o->calibrate = app.add_subcommand(
      "calibrate", "Learn the device offset t_hw on a split (lidar ranges as truth)");
  // Not ->required(): `calibrate merge` has no --dataset (Calibrate says it is missing).
  o->calibrate->add_option("--dataset", o->dataset, "Dataset folder (avd-build); required");
  o->calibrate->add_option("--split", o->split, "Split to calibrate on")->default_val("train");
  o->calibrate->add_option("--out", o->out, "calib.json to write (a shard folder with --shard)");
  o->calibrate->add_flag("--no-per-material", o->no_per_material,
                         "Only one t_hw per device, no per-material onset offsets");
  o->calibrate->add_option("--jobs", o->jobs, "Sequences at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  o->calibrate->add_flag("--fit-drift", o->fit_drift,
                         "Also fit the audio clock's drift per device (ppm) from events spread "
                         "over the recording (10 s or more; t_ref = 0): calib.json's drift_ppm");
  o->calibrate->add_option("--shard", o->shard,
                           "Run slice K of N (1-based: every N-th sequence from the K-th) into "
                           "--out as a shard folder; join with `avd-eval calibrate merge`");
  CLI::Option* clip_events = o->calibrate->add_option(
      "--clip-events", o->clip_events,
      "A long recording's events (`avd-eval clip --json` output) to calibrate on instead of a "
      "dataset: with --known or --self");
  o->calibrate
      ->add_option("--known", o->known,
                   "JSON of events at known ranges, {\"events\": [{\"t_video_s\", "
                   "\"range_m\"}]}: fits t_hw and the drift")
      ->needs(clip_events);
  o->calibrate
      ->add_flag("--self", o->self_calibrate,
                 "Self-calibration: the drift from events repeated at one spot of the frame (the "
                 "same range over time); t_hw from --t-hw-s")
      ->needs(clip_events);
  o->calibrate
      ->add_option("--spot-radius-px", o->spot_radius_px,
                   "--self: events this near in the frame are one spot (default 12)")
      ->check(RealIn(0.5, 1e4));
  o->calibrate
      ->add_option("--t-hw-s", o->calibrate_t_hw_s,
                   "--self: the device offset to write beside the drift (default 0)")
      ->check(RealIn(-10, 10));
  o->calibrate->footer(
      "Examples:\n"
      "  avd-eval calibrate --dataset avd --split train --out calib.json\n"
      "  avd-eval calibrate --dataset avd --out c1 --shard 1/2 (and 2/2 into c2)\n"
      "  avd-eval calibrate merge c1 c2 --out calib.json   # the unsharded calib.json\n"
      "  avd-eval clip long.mov --json > ev.json\n"
      "  avd-eval calibrate --clip-events ev.json --known known.json --out calib.json\n"
      "  avd-eval calibrate --clip-events ev.json --self --t-hw-s 0.031 --out calib.json\n");
  o->calibrate_merge = o->calibrate->add_subcommand(
      "merge", "Join the shard folders of one `calibrate --shard` into calib.json");
  o->calibrate_merge->add_option("shards", o->merge_shards, "Shard folders")->required();
  o->calibrate_merge->add_option("--out", o->out, "calib.json to write")->required();

  o->run = app.add_subcommand(
      "run", "Run the pipeline over a split, write predictions.jsonl and score it");
  o->run->add_option("--dataset", o->dataset, "Dataset folder")->required();
  o->run->add_option("--split", o->split, "Split")->default_val("test");
  o->run->add_option("--calibration", o->calibration, "calib.json from `avd-eval calibrate`");
  o->run->add_option("--fps", o->fps, "Frame rates (every n-th frame of the clip)")
      ->delimiter(',')
      ->default_str("240")
      ->check(RealIn(1, 1000));
  o->run->add_option("--interp", o->interps, "flow, center, bbox, none, centroid")
      ->delimiter(',')
      ->default_str("flow");
  o->run->add_option("--bins-m", o->bins_m, "Distance bin edges in metres")
      ->delimiter(',')
      ->default_str("10,30")
      ->check(RealIn(0.01, 10000));
  o->run
      ->add_option("--bracket-slack", o->bracket_slack_frac,
                   "Share of a frame interval the true bracket is widened by (0: strict)")
      ->default_str("0.25")
      ->check(RealIn(0, 1));
  o->run
      ->add_option("--report", o->report,
                   "Folder for report.json, report.md, events.csv, predictions.jsonl")
      ->required();
  o->run->add_option("--jobs", o->jobs, "Sequences at once (default: one per core)")
      ->check(WholeIn(0, 1024));
  o->run->add_option("--sequence", o->sequences,
                     "Only this sequence of the split (repeatable; scores cover only these): to "
                     "look into one event with the notes in the report's notes.jsonl");
  o->run
      ->add_option("--event-model", o->event_models,
                   "MAVNet ONNX (scripts/train-mavnet.py): its events scored beside the "
                   "pipeline's, as method mavnet:<stem> (repeatable; docs/models.md)")
      ->check(CLI::ExistingFile);
  o->run
      ->add_option("--depth-model", o->depth_models,
                   "Depth regressor ONNX (scripts/train-depth.py): ranges for every method's "
                   "events, as <method>+depth:<stem> (repeatable; docs/models.md)")
      ->check(CLI::ExistingFile);
  o->run
      ->add_option("--event-threshold", o->event_threshold,
                   "Relevance at which an event model's window holds an event")
      ->default_str("0.5")
      ->check(RealIn(0.01, 0.99));
  AddPageOptions(o->run, o);
  o->run->add_option("--shard", o->shard,
                     "Run slice K of N (1-based: every N-th sequence from the K-th) into --report "
                     "as a shard folder, unscored; join with `avd-eval merge`");

  o->merge = app.add_subcommand(
      "merge", "Join the shard folders of one `run --shard` and score them: the unsharded report");
  o->merge->add_option("shards", o->merge_shards, "Shard folders")->required();
  o->merge->add_option("--report", o->report, "Report folder")->required();
  AddPageOptions(o->merge, o);

  o->score = app.add_subcommand("score", "Score any model's predictions.jsonl against a split");
  o->score->add_option("--dataset", o->dataset, "Dataset folder")->required();
  o->score->add_option("--split", o->split, "Split")->default_val("test");
  o->score
      ->add_option("--predictions", o->predictions,
                   "predictions.jsonl (schemas/predictions.schema.json)")
      ->required();
  o->score->add_option("--bins-m", o->bins_m, "Distance bin edges in metres")
      ->delimiter(',')
      ->default_str("10,30")
      ->check(RealIn(0.01, 10000));
  o->score
      ->add_option("--bracket-slack", o->bracket_slack_frac,
                   "Share of a frame interval the true bracket is widened by (0: strict)")
      ->default_str("0.25")
      ->check(RealIn(0, 1));
  o->score->add_option("--report", o->report, "Report folder")->required();
  AddPageOptions(o->score, o);

  o->clip = app.add_subcommand("clip", "The pipeline on one clip: how far away was that bang?");
  o->clip->add_option("file", o->file, "Clip (MOV/MP4, 240 fps slow motion)")->required();
  CLI::Option* clip_cal = o->clip->add_option("--calibration", o->calibration, "calib.json");
  o->clip
      ->add_option(
          "--t-hw-s", o->t_hw_s,
          "Device offset in seconds (instead of a calibration): how late the audio clock runs; "
          "T = t_audio - t_video - t_hw_s (the paper's T_hardware is -t_hw_s)")
      ->excludes(clip_cal)
      ->check(RealIn(-10, 10));
  o->clip
      ->add_option("--drift-ppm", o->drift_ppm,
                   "The audio clock's drift against the video clock, ppm (+ runs fast), from the "
                   "clip's start: t_audio' = t_audio - t_hw - drift (t - t_ref); overrides the "
                   "calibration's")
      ->check(RealIn(-1000, 1000));
  o->clip->add_option("--temperature-c", o->temperature_c, "Air temperature (default 20)")
      ->check(RealIn(-50, 60));
  o->clip
      ->add_option("--focal-px", o->focal_px,
                   "The camera's focal length in the clip's own pixels, when known: the object's "
                   "apparent size then bounds its range (a sound from farther is not its sound)")
      ->check(RealIn(1, 1e6));
  o->clip->add_flag("--json", o->json, "Print one JSON object");
  o->clip->add_option("--strip", o->strip_dir,
                      "Also draw each event's strip into this folder (CLIP_K.png + .json): the "
                      "frames around the contact, the audio and the time marks");
  o->clip->add_option("--strip-frames", o->strip_frames, "Frames a side in a strip (default 4)")
      ->check(WholeIn(1, 32));
  o->clip
      ->add_option("--stream", o->stream,
                   "auto: a clip longer than --stream-after-s is processed as a stream, a window "
                   "around each candidate sound decoded at a time (memory independent of its "
                   "length); on; off: decoded whole into memory")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  o->clip->add_option("--stream-after-s", o->stream_after_s, "Length that streams (default 5)")
      ->check(RealIn(0, 1e6));
}

namespace {
// avd-eval calibrate: t_hw_s (and per-material offsets) from a split's events at known ranges;
// with --shard, a slice of its run into a shard folder; `calibrate merge` joins them.
// avd-eval calibrate --clip-events: a long recording's t_hw and drift from its own events.
void CalibrateClip(const EvalCommandOptions& o, const OutputKind& kind, std::ostream& out) {
  if (o.known.empty() == !o.self_calibrate) {
    throw Error("avd-eval", "calibrate --clip-events: give one of --known FILE or --self",
                ErrorKind::kUsage);
  }
  std::vector<std::filesystem::path> inputs{o.clip_events};
  if (!o.known.empty()) inputs.emplace_back(o.known);
  const OutputTarget target(o.out, kind, inputs);
  eval::ClipCalibrateOptions co;
  const std::vector<eval::ClipEvent> events =
      eval::ReadClipEvents(o.clip_events, &co.temperature_c);
  co.spot_radius_px = o.spot_radius_px;
  co.t_hw_s = o.calibrate_t_hw_s;
  const eval::CalibrationResult r =
      o.self_calibrate ? eval::SelfCalibrateDrift(events, co)
                       : eval::CalibrateFromKnown(events, eval::ReadKnownEvents(o.known), co);
  json j = r.ToJson();
  j["drift"] = {{"recording", r.drift}};
  j["clip_events"] = o.clip_events;
  avd::json::Validate(j, avd::json::Schema("calibration"), "calibration (generated)");
  WriteFileAtomic(target.path(), j.dump(2) + "\n");
  char buf[200];
  const json& fit = r.drift;
  if (fit.value("fitted", false)) {
    std::snprintf(buf, sizeof(buf),
                  "avd-eval: t_hw = %.4f ms%s, drift %+.3f ppm (+- %.3f) from %d events, %d "
                  "outlier(s) -> ",
                  r.calibration.t_hw_s * 1e3, o.self_calibrate ? " (given)" : "",
                  fit["drift_ppm"].get<double>(), fit["stderr_ppm"].get<double>(),
                  fit["events"].get<int>(), fit["outliers"].get<int>());
  } else {
    std::snprintf(buf, sizeof(buf), "avd-eval: t_hw = %.4f ms, no drift (%s) -> ",
                  r.calibration.t_hw_s * 1e3, fit.value("reason", std::string()).c_str());
  }
  out << buf << o.out << "\n";
}

void Calibrate(const EvalCommandOptions& o, const eval::RunOptions& ro_in, std::ostream& out) {
  static const OutputKind kCalibration{"avd-eval", "calibration", "", "avd-calibration", ""};
  if (!o.clip_events.empty()) {
    if (o.out.empty()) throw Error("avd-eval", "calibrate: --out is required", ErrorKind::kUsage);
    CalibrateClip(o, kCalibration, out);
    return;
  }
  const bool merge = o.calibrate_merge->parsed(), sharded = !o.shard.empty();
  if (o.out.empty()) throw Error("avd-eval", "calibrate: --out is required", ErrorKind::kUsage);
  if (!merge && o.dataset.empty())
    throw Error("avd-eval", "calibrate: --dataset is required", ErrorKind::kUsage);
  const std::vector<std::filesystem::path> shards(o.merge_shards.begin(), o.merge_shards.end());
  const OutputTarget target(o.out, sharded ? eval::CalibrateShardOutputKind() : kCalibration,
                            merge ? shards : std::vector<std::filesystem::path>{o.dataset});
  eval::RunOptions ro = eval::CalibrationRun(ro_in);
  // What the calibration depends on besides the predictions: shards join only when it is equal.
  json run = {{"dataset", o.dataset},
              {"split", o.split},
              {"per_material", !o.no_per_material},
              {"fit_drift", o.fit_drift}};
  std::vector<eval::Prediction> preds;
  if (merge) {
    eval::MergedRun m = eval::MergeRunShards(shards, eval::CalibrateShardOutputKind());
    run = m.run;
    ro.dataset = run["dataset"].get<std::string>();
    ro.split = run["split"].get<std::string>();
    preds = std::move(m.predictions);
  } else {
    if (sharded) std::tie(ro.shard_index, ro.shard_count) = ParseShard(o.shard, "avd-eval");
    eval::RunTiming timing;
    preds = eval::RunOnSplit(ro, pipeline::Calibration{}, &timing);
    if (sharded) {
      eval::WriteRunShard(target.path(), run, ro.shard_index, ro.shard_count, preds, timing,
                          eval::CalibrateShardOutputKind());
      out << "avd-eval: calibrate shard " << o.shard << ": " << timing.sequences << " sequences, "
          << preds.size() << " events -> " << target.path().string() << "\n";
      return;
    }
  }
  eval::CalibrateOptions co;
  co.per_material = run["per_material"].get<bool>();
  co.fit_drift = run.value("fit_drift", false);
  const eval::CalibrationResult r = eval::CalibrateFromPredictions(ro, std::move(preds), co);
  json j = r.ToJson();
  j["dataset"] = run["dataset"];
  j["split"] = run["split"];
  avd::json::Validate(j, avd::json::Schema("calibration"), "calibration (generated)");
  WriteFileAtomic(target.path(), j.dump(2) + "\n");
  char buf[160];
  std::snprintf(buf, sizeof(buf),
                "avd-eval: t_hw = %.4f ms from %d events (%d rejected, spread %.4f ms) -> ",
                r.calibration.t_hw_s * 1e3, r.events, r.rejected, r.spread_s * 1e3);
  out << buf << o.out << "\n";
  if (!r.drift.is_null()) {
    for (const auto& [device, fit] : r.drift.items()) {
      if (fit.value("fitted", false)) {
        std::snprintf(buf, sizeof(buf),
                      "avd-eval: drift %+.2f ppm (+- %.2f) for %s from %d events over %.0f s, "
                      "%d outlier(s)\n",
                      fit["drift_ppm"].get<double>(), fit["stderr_ppm"].get<double>(),
                      device.c_str(), fit["events"].get<int>(), fit["span_s"].get<double>(),
                      fit["outliers"].get<int>());
        out << buf;
      } else {
        out << "avd-eval: no drift for " << device << ": " << fit.value("reason", "") << "\n";
      }
    }
  }
}

// Everything a run's report depends on besides its predictions: shards join only when theirs
// are equal, and their merge scores with it (avd-eval merge).
json RunJson(const EvalCommandOptions& o, const pipeline::Calibration& cal) {
  return {{"dataset", o.dataset},
          {"split", o.split},
          {"calibration_path", o.calibration},
          {"calibration", o.calibration.empty() ? json(nullptr) : cal.ToJson()},
          {"fps", o.fps},
          {"interps", o.interps},
          {"event_models", o.event_models},
          {"depth_models", o.depth_models},
          {"event_threshold", o.event_threshold},
          {"sequences", o.sequences},
          {"bins_m", o.bins_m},
          {"bracket_slack_frac", o.bracket_slack_frac}};
}

// A run's predictions scored against its split (RunJson), with its calibration and timing.
eval::ScoreResult RunReport(const json& run, const std::vector<eval::Prediction>& preds,
                            const eval::RunTiming& timing) {
  eval::GroundTruth truth =
      eval::LoadGroundTruth(run["dataset"].get<std::string>(), run["split"].get<std::string>());
  const auto only = run["sequences"].get<std::vector<std::string>>();
  if (!only.empty()) {
    std::erase_if(truth.sequences, [&](const eval::SequenceTruth& s) {
      return std::find(only.begin(), only.end(), s.id) == only.end();
    });
  }
  eval::ScoreOptions so;
  so.bins_m = run["bins_m"].get<std::vector<double>>();
  so.bracket_slack_frac = run["bracket_slack_frac"].get<double>();
  eval::ScoreResult res = eval::Score(truth, preds, so);
  res.report["calibration"] = run["calibration"];
  res.report["timing"] = {
      {"seconds", timing.seconds}, {"sequences", timing.sequences}, {"frames", timing.frames}};
  if (!timing.models.empty()) {
    res.report["timing"]["models"] = json::array();
    for (const eval::ModelTiming& m : timing.models)
      res.report["timing"]["models"].push_back(m.ToJson());
  }
  if (run["calibration"].is_null())
    res.report["notes"].push_back("no --calibration: t_hw = 0, ranges carry the device offset");
  return res;
}

eval::PageOptions Page(const EvalCommandOptions& o, const std::string& dataset,
                       const std::string& split) {
  eval::PageOptions p;
  p.dataset = dataset;
  p.split = split;
  p.strips = !o.no_strips;
  p.strip_frames = o.strip_frames;
  p.jobs = o.jobs;
  return p;
}

// avd-eval run: the pipeline over a split, scored, the report written whole; with --shard, a
// slice of it into a shard folder for `avd-eval merge`.
void Run(const EvalCommandOptions& o, eval::RunOptions ro, std::ostream& out) {
  const bool sharded = !o.shard.empty();
  if (sharded) std::tie(ro.shard_index, ro.shard_count) = ParseShard(o.shard, "avd-eval");
  const OutputTarget target(o.report,
                            sharded ? eval::RunShardOutputKind() : eval::ReportOutputKind(),
                            {o.dataset, o.calibration}, "--report");
  ro.fps = o.fps;
  ro.event_models.assign(o.event_models.begin(), o.event_models.end());
  ro.depth_models.assign(o.depth_models.begin(), o.depth_models.end());
  ro.scan.threshold = o.event_threshold;
  ro.sequences = o.sequences;
  ro.interps.clear();
  for (const std::string& s : o.interps) ro.interps.push_back(pipeline::ParseInterp(s));
  pipeline::Calibration cal;
  if (!o.calibration.empty()) cal = LoadCalibration(o.calibration);
  eval::RunTiming timing;
  const std::vector<eval::Prediction> preds = eval::RunOnSplit(ro, cal, &timing);
  if (sharded) {
    eval::WriteRunShard(target.path(), RunJson(o, cal), ro.shard_index, ro.shard_count, preds,
                        timing);
    out << "avd-eval: shard " << o.shard << ": " << timing.sequences << " sequences, "
        << preds.size() << " predictions -> " << target.path().string() << "\n";
    return;
  }
  const eval::ScoreResult res = RunReport(RunJson(o, cal), preds, timing);
  // Everything is computed before anything is written, and written as one folder: a run that
  // fails or is killed leaves the previous predictions and report together.
  const eval::PageOptions page = Page(o, o.dataset, o.split);
  eval::WriteReport(target.path(), res, &preds, &timing.notes, &page);
  out << eval::ReportMarkdown(res.report);
}

// avd-eval merge: the shards of one run joined in the unsharded run's order and scored.
void Merge(const EvalCommandOptions& o, std::ostream& out) {
  const std::vector<std::filesystem::path> shards(o.merge_shards.begin(), o.merge_shards.end());
  const OutputTarget target(o.report, eval::ReportOutputKind(), shards, "--report");
  const eval::MergedRun m = eval::MergeRunShards(shards);
  const eval::ScoreResult res = RunReport(m.run, m.predictions, m.timing);
  const eval::PageOptions page =
      Page(o, m.run["dataset"].get<std::string>(), m.run["split"].get<std::string>());
  eval::WriteReport(target.path(), res, &m.predictions, &m.timing.notes, &page);
  out << eval::ReportMarkdown(res.report);
}

// avd-eval score: another method's predictions scored like the pipeline's.
void ScorePredictions(const EvalCommandOptions& o, std::ostream& out) {
  const OutputTarget target(o.report, eval::ReportOutputKind(), {o.dataset, o.predictions},
                            "--report");
  const std::vector<eval::Prediction> preds = eval::ReadPredictions(o.predictions);
  eval::ScoreResult res =
      eval::Score(eval::LoadGroundTruth(o.dataset, o.split), preds, ScoreOpts(o));
  const eval::PageOptions page = Page(o, o.dataset, o.split);
  eval::WriteReport(target.path(), res, &preds, nullptr, &page);
  out << eval::ReportMarkdown(res.report);
}

// What avd-eval clip read of a clip, whole or as a stream.
struct ClipFacts {
  int64_t frames = 0;
  cv::Size source_size, analysis_size;
  media::DecodeDamage damage;
  const pipeline::StreamResult* stream = nullptr;  // null: decoded whole
};

// avd-eval clip's JSON: the events with boxes in the clip's own pixels, and what they rest on.
json ClipJson(const EvalCommandOptions& o, const pipeline::Sequence& like, const ClipFacts& f,
              const pipeline::PipelineResult& r, const pipeline::Calibration& cal) {
  // Boxes in the clip's own pixels.
  const bool sized = f.analysis_size.width > 0 && f.analysis_size.height > 0;
  const double sx = sized ? static_cast<double>(f.source_size.width) / f.analysis_size.width : 1.0;
  const double sy =
      sized ? static_cast<double>(f.source_size.height) / f.analysis_size.height : 1.0;
  json events = json::array();
  for (const pipeline::Event& e : r.events) {
    events.push_back({{"t_video_s", e.t_video_s},
                      {"t_audio_s", e.t_audio_s},
                      {"range_m", e.range_m},
                      {"frame_e", e.frame_e},
                      {"frame_s", e.frame_s},
                      {"bbox",
                       {std::lround(e.bbox.x * sx), std::lround(e.bbox.y * sy),
                        std::lround(e.bbox.width * sx), std::lround(e.bbox.height * sy)}},
                      {"confidence", e.confidence},
                      // The device offset at this contact (with --drift-ppm: and the drift).
                      {"t_hw_s", e.t_hw_s}});
  }
  json j = {{"file", o.file},
            {"events", events},
            {"t_hw_s", cal.For(like.device, like.material)},
            {"drift_ppm", cal.DriftPpm(like.device)},
            {"calibrated", cal.calibrated},
            {"temperature_c", o.temperature_c},
            {"speed_of_sound_m_s", SpeedOfSound(o.temperature_c)},
            {"frames", f.frames},
            // What the stages saw, for a clip where nothing (or too little) came out: the frames'
            // analysis size, the visual turns and the audio candidates before pairing.
            {"analysis_size",
             sized ? json::array({f.analysis_size.width, f.analysis_size.height}) : json::array()},
            {"visual_candidates", r.visual_candidates},
            {"audio_candidates", r.audio_candidates},
            {"decode_errors",
             {{"damaged_frames", f.damage.damaged_frames},
              {"refused_packets", f.damage.refused_packets},
              {"first", f.damage.first}}},
            {"notes", r.notes}};
  if (f.stream != nullptr) {
    j["stream"] = {{"windows", f.stream->windows.size()},
                   {"frames_decoded", f.stream->frames_decoded},
                   {"longest_window_s",
                    [&] {
                      double m = 0;
                      for (const auto& w : f.stream->windows)
                        m = std::max(m, w.video_to_s - w.video_from_s);
                      return m;
                    }()},
                   {"candidates", f.stream->candidates},
                   {"duration_s", f.stream->duration_s},
                   // The most soundtrack held at once: a block and the windows' margins.
                   {"max_audio_held_s", f.stream->max_audio_held_s},
                   {"seconds",
                    {{"timestamps", f.stream->read_s},
                     {"audio", f.stream->scan_s},
                     {"decode", f.stream->decode_s},
                     {"pipeline", f.stream->pipeline_s}}}};
  }
  return j;
}

// avd-eval clip --strip DIR: DIR/<clip stem>_<K>.png (+ .json) for each event K (1-based).
void ClipStrips(const EvalCommandOptions& o, const pipeline::Sequence& seq,
                const pipeline::PipelineResult& r) {
  const std::filesystem::path dir = NormalizeOutputPath(o.strip_dir, "--strip");
  std::filesystem::create_directories(dir);
  const std::string stem = std::filesystem::path(o.file).stem().string();
  for (size_t k = 0; k < r.events.size(); ++k) {
    const std::string name = StrCat(stem, "_", k + 1);
    const eval::StripInput in =
        eval::ClipEventStrip(seq, r.events[k], o.strip_frames, StrCat(o.file, "  event ", k + 1));
    json meta = eval::WriteStrip(dir / (name + ".png"), in);
    meta["name"] = name;
    WriteFileAtomic(dir / (name + ".json"), meta.dump(1) + "\n");
  }
}

// avd-eval clip's output: the JSON, or a line per event.
void PrintClip(const EvalCommandOptions& o, const json& j, const pipeline::PipelineResult& r,
               const pipeline::Calibration& cal, const media::DecodeDamage& damage,
               std::ostream& out) {
  if (!damage.clean()) {
    LogWarning("avd-eval",
               StrCat(o.file, ": damaged data: the decoder concealed errors in ",
                      damage.damaged_frames, " frame(s) and refused ", damage.refused_packets,
                      " packet(s) (first: ", damage.first, "): the times below may be wrong"));
  }
  if (o.json) {
    out << j.dump(2) << "\n";
    return;
  }
  out << o.file << ": " << r.events.size() << " event(s)"
      << (cal.calibrated ? "" : " (uncalibrated: t_hw = 0)")
      << (damage.clean() ? "" : StrCat(" (DAMAGED: ", damage.total(), " decoder error(s))"))
      << "\n";
  for (const pipeline::Event& e : r.events) {
    char buf[200];
    std::snprintf(buf, sizeof(buf),
                  "  seen %.6f s (frames %d/%d)  heard %.6f s  ->  %.2f m  (confidence %.2f)\n",
                  e.t_video_s, e.frame_e, e.frame_s, e.t_audio_s, e.range_m, e.confidence);
    out << buf;
  }
}

// Whether avd-eval clip streams this clip (--stream; auto: by its video's length, as the
// container states it, else from its packets).
bool Streams(const EvalCommandOptions& o) {
  if (o.stream != "auto") return o.stream == "on";
  if (const double stated_s = media::ContainerVideoDurationS(o.file); stated_s > 0)
    return stated_s > o.stream_after_s;
  const std::vector<media::FrameTimestamp> t = media::ScanVideoTimestamps(o.file);
  return !t.empty() && t.back().pts_s - t.front().pts_s > o.stream_after_s;
}

// The visual detector looks at half the frames' size, as on a dataset's 224 px crops (112): at
// its default 112 px a whole 480 px frame shrinks a 48 px object (at 1280) to 4 px. On the
// seed-23 session's 160 clips: 115 -> 156 of 277 audible events found, 38 -> 54 reported
// without one near (the same share), 0.654 -> 0.700 s a clip (2026-12-21).
void SizeDetector(const cv::Size& frames, pipeline::PipelineOptions* po) {
  po->visual.max_size_px =
      std::max(po->visual.max_size_px, std::max(frames.width, frames.height) / 2);
}

// avd-eval clip on a long recording: window by window (pipeline/stream.h).
void ClipStream(const EvalCommandOptions& o, const pipeline::Calibration& cal,
                const pipeline::ClipLoadOptions& lo, pipeline::PipelineOptions po,
                std::ostream& out) {
  if (!o.strip_dir.empty()) {
    throw Error("avd-eval",
                "--strip draws from a clip decoded whole: give --stream off (a long recording's "
                "frames do not fit in memory)",
                ErrorKind::kUsage);
  }
  pipeline::Sequence like;
  like.id = o.file;
  like.temperature_c = o.temperature_c;
  like.focal_px = o.focal_px;
  pipeline::StreamOptions so;
  so.load = lo;
  {
    const media::VideoReader probe(o.file);
    SizeDetector(media::FitWithin(probe.info().width, probe.info().height, lo.max_size_px), &po);
  }
  const pipeline::Pipeline pipe{po};
  const pipeline::StreamResult s = pipeline::RunStream(o.file, pipe, cal, like, so);
  const ClipFacts facts{s.frames, s.source_size, s.analysis_size, s.damage, &s};
  PrintClip(o, ClipJson(o, like, facts, s.result, cal), s.result, cal, s.damage, out);
}

// avd-eval clip: one MOV/MP4 through the pipeline, its events printed (text or --json).
void Clip(const EvalCommandOptions& o, std::ostream& out) {
  pipeline::Calibration cal;
  if (!o.calibration.empty()) {
    cal = LoadCalibration(o.calibration);
  } else if (o.clip->count("--t-hw-s")) {
    cal.calibrated = true;
    cal.t_hw_s = o.t_hw_s;
  }
  if (o.clip->count("--drift-ppm")) {
    cal.drift_ppm = o.drift_ppm;
    cal.device_drift_ppm.clear();
  }
  pipeline::PipelineOptions po;
  po.threads = 0;  // one clip on its own: its stages on every core (the same results)
  const pipeline::ClipLoadOptions lo;
  if (Streams(o)) {
    ClipStream(o, cal, lo, po, out);
    return;
  }
  pipeline::Sequence seq = pipeline::LoadClip(o.file, lo);
  seq.temperature_c = o.temperature_c;
  if (o.focal_px > 0 && !seq.frames.empty() && seq.source_size.width > 0)
    seq.focal_px = o.focal_px * seq.frames[0].cols / seq.source_size.width;
  if (!seq.frames.empty()) SizeDetector(seq.frames[0].size(), &po);
  const pipeline::Pipeline pipe{po};
  const pipeline::PipelineResult r = pipe.Run(seq, cal);
  const ClipFacts facts{static_cast<int64_t>(seq.frames.size()), seq.source_size,
                        seq.frames.empty() ? cv::Size() : seq.frames[0].size(), seq.damage};
  const json j = ClipJson(o, seq, facts, r, cal);
  if (!o.strip_dir.empty()) ClipStrips(o, seq, r);
  PrintClip(o, j, r, cal, seq.damage, out);
}
}  // namespace

int RunEval(EvalCommandOptions& o, std::ostream& out) {
  eval::RunOptions ro;
  ro.dataset = o.dataset;
  ro.split = o.split;
  ro.jobs = o.jobs;
  if (o.calibrate->parsed()) {
    Calibrate(o, ro, out);
  } else if (o.run->parsed()) {
    Run(o, ro, out);
  } else if (o.score->parsed()) {
    ScorePredictions(o, out);
  } else if (o.merge->parsed()) {
    Merge(o, out);
  } else {
    Clip(o, out);
  }
  return 0;
}

}  // namespace avd::cli
