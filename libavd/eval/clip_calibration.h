// Calibrating a long recording from its own events (issue 17): `avd-eval clip --json` gives
// each event's t_video, t_audio and box on the recording's clocks; over minutes the audio clock
// drifts (7-33 ppm on consumer devices: 20 ppm over 10 min is 12 ms, 4 m), so the offset is a
// line t_hw + drift (t - t_ref) on the recording's clocks.
//  - Known ranges: a few events noted at a known range (a tape, a marker) give each its offset
//    t_audio - t_video - range (1/v - 1/c) (paper §III); the line through them (Theil-Sen, pairs
//    10 ms off it dropped and fitted again) gives both t_hw and the drift.
//  - Self-calibration: without any range, events repeated at one spot (the same anchor, seen at
//    the same place in a fixed camera's frame) must give the same range, so their raw offsets
//    t_audio - t_video rise only by the drift; the slope is pooled over every pair within a spot
//    (Theil-Sen), each spot's own level left free. The drift alone: t_hw is not observable.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/eval/runner.h"

namespace avd::eval {

// One event of `avd-eval clip --json` (its "events" rows).
struct ClipEvent {
  double t_video_s = 0;
  double t_audio_s = 0;
  double range_m = 0;
  double x_px = 0, y_px = 0;  // the box's centre at I_e, in the clip's pixels
  double size_px = 0;         // the box's larger side
};

// An event whose range is known, at about t_video_s on the video clock.
struct KnownEvent {
  double t_video_s = 0;
  double range_m = 0;
};

// The events of `avd-eval clip --json` output; errors name the file and the JSON path.
std::vector<ClipEvent> ReadClipEvents(const std::string& path, double* temperature_c);
// {"events": [{"t_video_s", "range_m"}, ...]} (or the bare array).
std::vector<KnownEvent> ReadKnownEvents(const std::string& path);

struct ClipCalibrateOptions {
  double temperature_c = 20;
  double match_s = 0.05;   // a known event takes the clip's event nearest it within this
  double min_span_s = 10;  // the drift needs events spread over this much of the recording
  // Self-calibration: events whose boxes' centres lie within this of a spot's (and sizes within
  // a factor 1.5) are that spot's; spots with fewer than min_spot_events are left out; pairs
  // closer in time than min_pair_s are left out (their slope is mostly the timing noise).
  double spot_radius_px = 12;
  int min_spot_events = 3;
  double min_pair_s = 5;
  double t_hw_s = 0;  // self-calibration: the device offset written beside the drift
  void Check() const;
};

// t_hw and the drift from the known events (3 or more over min_span_s; fewer: t_hw alone, the
// reason in result.drift); t_ref is the known events' median time, where t_hw is best known.
// result.drift holds the fit ({"events", "outliers", "span_s", "drift_ppm", "stderr_ppm",
// "matched"}).
CalibrationResult CalibrateFromKnown(const std::vector<ClipEvent>& events,
                                     const std::vector<KnownEvent>& known,
                                     const ClipCalibrateOptions& options);

// The drift from events repeated at one spot (ClipCalibrateOptions), t_hw as given (at t_ref 0,
// the recording's start). result.drift
// holds {"mode": "self", "spots", "events", "pairs", "outliers", "drift_ppm", "stderr_ppm"}.
CalibrationResult SelfCalibrateDrift(const std::vector<ClipEvent>& events,
                                     const ClipCalibrateOptions& options);

}  // namespace avd::eval
