// The pipeline's own segmentation of a recording's object (paper §V): where no truth has masks
// (real recordings), cut-and-paste, pairs and training need the object's mask in every frame it
// is seen and the times of its collisions. The events are the pipeline's (Pipeline::Run); the
// mask is the foreground blob its most confident event's object makes, followed frame by frame
// from that event's I_e back to where it came into view and forward until it leaves the frames
// or is taken away (once it lies still, Foreground absorbs it: it is kept where it lies, as
// long as its pixels still differ from the background it lay on).
#pragma once

#include <limits>
#include <opencv2/core.hpp>
#include <vector>

#include "libavd/pipeline/pipeline.h"

namespace avd::pipeline {

struct SegmentOptions {
  PipelineOptions pipeline;
  Interp interp = Interp::kFlow;  // the events' contact times
  // The object moves less than its own size between frames at 240 fps, so each frame takes the
  // blob that overlaps the last mask most; at lower rates, the nearest within this share of the
  // frame height.
  double gate_frac = 0.2;
  int min_area_px = 6;
  // A blob this many times larger (or smaller) than the object at the seed contact is something
  // else (the hand that threw it, a shadow joined to it, a fragment): the track ends there.
  double max_area_ratio = 3.0;
  // An event is the seed object's when its mask at I_e overlaps the track's by this IoU.
  double same_object_iou = 0.3;
  void Check() const;
};

struct Segmentation {
  std::vector<Event> events;   // the seed object's, by contact time
  std::vector<cv::Mat> masks;  // one per frame: CV_8U 0/1, or empty where the object is not seen
  int dropped_events = 0;      // the pipeline's events on other things, or with another sound
};

// Empty (no events, no masks) when the pipeline finds no collision. `known_range_m` (the
// lidar's, NaN when unknown): without a calibration each sound is looked for over every device
// offset in [uncalibrated_t_hw_min_s, max]; a sound that puts the device offset outside those
// bounds at the known range is another sound (a knock, a far impact), and its event is dropped.
Segmentation SegmentObject(const Sequence& seq, const Calibration& calibration,
                           const SegmentOptions& options = {},
                           double known_range_m = std::numeric_limits<double>::quiet_NaN());

}  // namespace avd::pipeline
