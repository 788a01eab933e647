// Event level, the visual half (paper §IV-A): moving things found at low fps and low resolution
// (foreground and dense optical flow), tracked; a collision is where a falling track turns: its
// downward motion stops or reverses abruptly (gravity alone turns it smoothly).
#pragma once

#include <opencv2/core.hpp>
#include <vector>

#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/sequence.h"

namespace avd::pipeline {

struct VisualEventOptions {
  double low_fps = 60;            // frames looked at
  int max_size_px = 112;          // their size
  int min_area_px = 10;           // at that size
  double min_speed_frac = 0.5;    // incoming speed, in frame heights per second
  double turn_frac = 0.6;         // the downward speed lost at the turn, as a share of the incoming
  double gate_frac = 0.25;        // a track continues within this share of the frame height
  double still_gate_frac = 0.08;  // or, once it has stopped, this share
  double min_separation_s = 0.06;
  void Check() const;
};

struct VisualCandidate {
  double t_s = 0;        // the low-fps frame at the turn
  int frame = 0;         // its index in the sequence
  cv::Point2d centroid;  // full-resolution pixels
  cv::Rect box;
  double speed_px_s = 0;  // incoming vertical speed, full-resolution pixels
  int track = 0;
  double score = 0;  // 0..1
};

class VisualEventDetector {
 public:
  explicit VisualEventDetector(const VisualEventOptions& options = {});
  // threads: the looked-at frames' masks and flow side by side (1: in turn; 0: one per hardware
  // thread); the tracks and turns are the same either way.
  std::vector<VisualCandidate> Detect(const Sequence& seq, const Foreground& fg,
                                      int threads = 1) const;

 private:
  VisualEventOptions o_;
};

}  // namespace avd::pipeline
