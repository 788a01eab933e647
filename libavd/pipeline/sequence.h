// What the pipeline works on: one recording's frames with their own PTS and its audio with the
// time of its first sample (design §3), however it was loaded (a dataset sequence, a clip).
#pragma once

#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "libavd/media/types.h"

namespace avd::pipeline {

struct Sequence {
  std::string id;
  std::vector<cv::Mat> frames;  // CV_8UC3 (channel order does not matter)
  std::vector<double> pts_s;    // one per frame, the container's PTS
  std::vector<float> audio;     // mono
  int audio_rate = 48000;
  double audio_t0_s = 0.0;
  double temperature_c = 20.0;
  std::string device;    // calibration key ("make model")
  std::string material;  // when known (a dataset's manifest)
  // The camera's focal length and principal point in the frames' pixels, when known (a
  // dataset's manifest, `avd-eval clip --focal-px`); focal_px 0: unknown. A known focal length
  // turns the object's apparent size into a range prior (PipelineOptions::object_size_*).
  double focal_px = 0;
  // In the frames' pixels; may lie outside a crop (negative). Unknown: the frames' centre.
  std::optional<cv::Point2d> principal_px;
  cv::Size source_size;  // the frames' size in the file before any scaling (LoadClip; else empty)
  // What the decoders reported damaged while LoadClip read the clip (video and audio added up):
  // timing on damaged frames is not to be trusted, so callers report it.
  media::DecodeDamage damage;

  // Every n-th frame from `phase` (the lower-fps view of a 240 fps clip, paper Table III).
  Sequence Subsampled(int n, int phase = 0) const;
  double FrameInterval() const;  // mean PTS step
};

// The mean PTS step of frames with these PTS (0 for fewer than two).
double MeanFrameInterval(const std::vector<double>& pts_s);

// Which n-th frame gives `fps` from frames with these PTS (their mean rate over fps, rounded; at
// least 1): the runner subsamples with it and the scorer rebuilds the lower-fps brackets with it.
int SubsampleStep(const std::vector<double>& pts_s, double fps);

// Refuses (a usage error) an `fps` these frames do not give by taking every n-th: their mean rate
// over a whole n, to 0.5 % (a 240 fps clip gives 240, 120, 80, 60, 48, 40, 30, ...; not 7, which
// would run at 7.06 and be reported as 7), or more than their own rate. `what` names them.
void CheckSubsampleRate(const std::vector<double>& pts_s, double fps, const std::string& what);

struct ClipLoadOptions {
  int max_size_px = 480;  // frames are scaled so that neither side exceeds this (0: native)
  int audio_rate_hz = 48000;
};

// Decodes a clip through libavd/media (per-frame PTS, first-sample time after priming).
Sequence LoadClip(const std::string& path, const ClipLoadOptions& options = {});

}  // namespace avd::pipeline
