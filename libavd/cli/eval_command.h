// avd-eval: calibrate t_hw, run the pipeline over a split, score any predictions, or time one clip.
#pragma once

#include <ostream>
#include <string>
#include <vector>

#include "libavd/cli/cli_fwd.h"

namespace avd::cli {

struct EvalCommandOptions {
  CLI::App* calibrate = nullptr;
  CLI::App* run = nullptr;
  CLI::App* score = nullptr;
  CLI::App* clip = nullptr;
  CLI::App* merge = nullptr;
  CLI::App* calibrate_merge = nullptr;    // avd-eval calibrate merge SHARDS --out calib.json
  std::vector<std::string> merge_shards;  // merge: the shard folders of one `run --shard`
  std::string shard;                      // run: "K/N"
  std::string dataset;
  std::string split;
  std::string out;
  std::string calibration;
  std::vector<double> fps = {240};
  std::vector<std::string> interps = {"flow"};
  std::string report;
  std::string predictions;
  std::string file;
  double t_hw_s = 0;
  double drift_ppm = 0;    // clip: --drift-ppm (the audio clock's drift from the clip's start)
  bool fit_drift = false;  // calibrate: --fit-drift
  // calibrate on a long recording's own events (`avd-eval clip --json`): --clip-events with
  // --known (events at known ranges: t_hw and drift) or --self (drift from repeated spots).
  std::string clip_events, known;
  bool self_calibrate = false;
  double spot_radius_px = 12;
  double calibrate_t_hw_s = 0;  // --self: the device offset written beside the drift
  double temperature_c = 20;
  double focal_px = 0;  // clip: the camera's focal length in the clip's pixels (0: unknown)
  bool no_per_material = false;
  bool json = false;
  int jobs = 0;
  std::vector<double> bins_m = {10, 30};
  double bracket_slack_frac = 0.25;
  std::vector<std::string> event_models;  // run: MAVNet ONNX files (docs/models.md)
  std::vector<std::string> depth_models;  // run: depth regressor ONNX files
  std::vector<std::string> sequences;     // run: only these sequence ids
  double event_threshold = 0.5;
  // The report page (run, score, merge): its strips, k frames a side; clip: --strip DIR.
  bool no_strips = false;
  int strip_frames = 4;
  // clip: "auto" streams a recording longer than stream_after_s (a window around each candidate
  // sound decoded at a time; pipeline/stream.h), "on" always, "off" never (the clip in memory).
  std::string stream = "auto";
  double stream_after_s = 5.0;
  std::string strip_dir;
};

void AddEvalOptions(CLI::App& app, EvalCommandOptions* options);
int RunEval(EvalCommandOptions& options, std::ostream& out);

}  // namespace avd::cli
