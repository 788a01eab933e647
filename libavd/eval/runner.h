// Running the pipeline over a dataset split (avd-eval run / calibrate): sequences in parallel,
// lower frame rates by taking every n-th frame of the 240 fps clip (paper Table III).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "libavd/dataset/reader.h"
#include "libavd/eval/predictions.h"
#include "libavd/pipeline/pipeline.h"

namespace avd::eval {

struct RunOptions {
  std::filesystem::path dataset;
  std::string split = "test";
  std::vector<double> fps = {240};
  std::vector<pipeline::Interp> interps = {pipeline::Interp::kFlow};
  pipeline::PipelineOptions pipeline;
  // Learned models (docs/models.md), scored beside the physics pipeline: each event model's
  // events (method "mavnet:<file stem>"), and each depth model's ranges for the events of every
  // method ("<method>+depth:<stem>", or "+depth-no-rgbf:" for a model without the RGB-F input).
  std::vector<std::filesystem::path> event_models;
  std::vector<std::filesystem::path> depth_models;
  pipeline::EventScanOptions scan;
  int jobs = 0;
  bool progress = true;
  // Only these sequences of the split (avd-eval run --sequence; empty: all). Unknown ids are a
  // usage error.
  std::vector<std::string> sequences;
  // Shard K of N (1-based; 0: the whole run): every N-th of those sequences from the K-th
  // (avd-eval run --shard, joined by avd-eval merge: eval/run_shard.h).
  int shard_index = 0;
  int shard_count = 0;
  void Check() const;
};

pipeline::Sequence ToPipelineSequence(const dataset::SequenceData& s);

// The inference cost of one learned model over the run.
struct ModelTiming {
  std::string method, kind, path;  // kind: "event" or "depth"
  double seconds = 0;              // in the model's runs (inputs built and network run)
  int64_t runs = 0;                // network runs (event models: windows scanned)
  int64_t events = 0;              // events it gave (event) or ranged (depth)
  nlohmann::json ToJson() const;
};

struct RunTiming {
  double seconds = 0;
  int sequences = 0;
  int frames = 0;
  std::vector<ModelTiming> models;
  // What the pipeline noted (dropped turns, unheard windows, range priors): one object per
  // sequence × fps × method × interp, {"sequence", "fps", "method", "interp", "notes"}, in the
  // split's order (the report's notes.jsonl).
  std::vector<nlohmann::json> notes;
  // The sequences run, in order, and each one's place among the whole run's (not a shard's).
  std::vector<std::string> sequence_ids;
  std::vector<int> sequence_places;
};

std::vector<Prediction> RunOnSplit(const RunOptions& options,
                                   const pipeline::Calibration& calibration,
                                   RunTiming* timing = nullptr);

struct CalibrationResult {
  pipeline::Calibration calibration;
  int events = 0;
  int rejected = 0;     // pairs too far from the consensus (mismatched sounds)
  double spread_s = 0;  // median absolute deviation of the offsets
  // With CalibrateOptions::fit_drift: the drift fit per device ({"events", "outliers",
  // "span_s", "drift_ppm", "stderr_ppm"} or {"fitted": false, "reason"}), calib.json's "drift".
  nlohmann::json drift = nullptr;
  nlohmann::json ToJson() const;  // schemas/calibration.schema.json
};

struct CalibrateOptions {
  bool per_material = true;
  // Fit the audio clock's drift too (issue 17): per device, the offsets against their contacts'
  // video times by a Theil-Sen line (pairs 10 ms off it dropped, then fitted again), t_ref = 0
  // (the recording's start); t_hw and the material offsets then come from the detrended offsets.
  // Needs events spread over at least min_drift_span_s of recording; else no drift is fitted.
  bool fit_drift = false;
  double min_drift_span_s = 10;
};

// t_hw per device (and per material with `per_material`) from the split's lidar ranges: the
// median of t_audio − t_video − range·(1/v − 1/c) over every detected event.
CalibrationResult CalibrateOnSplit(const RunOptions& options, bool per_material);

// CalibrateOnSplit in its two steps, for `avd-eval calibrate --shard` and its merge: the run it
// makes (uncalibrated, the highest of options.fps, flow only), then the calibration from that
// run's predictions (all of the split's, in the run's order).
RunOptions CalibrationRun(const RunOptions& options);
CalibrationResult CalibrateFromPredictions(const RunOptions& calibration_run,
                                           std::vector<Prediction> predictions, bool per_material);
CalibrationResult CalibrateFromPredictions(const RunOptions& calibration_run,
                                           std::vector<Prediction> predictions,
                                           const CalibrateOptions& options);

// The Theil-Sen slope of y against t (the median of the pairwise slopes; at most ~20K pairs, a
// deterministic sample beyond), NaN for fewer than two distinct t.
double TheilSenSlope(const std::vector<double>& t, const std::vector<double>& y);

// The drift of offsets `y` (s) against their video times `t` (s): a Theil-Sen line, the samples
// over 10 ms off it dropped (mismatched sounds) and the line fitted again; its slope (s a second)
// and in `fit` {"fitted", "events", "outliers", "span_s", "drift_ppm", "stderr_ppm"}; NaN with
// {"fitted": false, "reason"} for fewer than 3 samples or a span under min_span_s.
double FitDriftLine(const std::vector<double>& t, const std::vector<double>& y, double min_span_s,
                    nlohmann::json* fit);

}  // namespace avd::eval
