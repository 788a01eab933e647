// A long recording through the pipeline as a stream (issue 17): minutes of 240 fps video do not
// fit in memory as decoded frames (10 min at 480x270 is 56 GB), and most of them show nothing
// happening. Every event is a sound (paper §IV-A pairs visual turns with later sounds), so the
// soundtrack is scanned first for candidate onsets; around each, the frames in which its sight
// can lie (from the farthest range and the offset's bounds) are decoded by seeking, with the
// audio around them, as one Sequence on the recording's own clocks; the pipeline runs on each
// window and the events are gathered. Memory holds one window's frames and the soundtrack
// (48 kHz mono floats: 11.5 MB a minute).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/media/types.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/pipeline/pipeline.h"
#include "libavd/pipeline/sequence.h"

namespace avd::pipeline {

struct StreamOptions {
  ClipLoadOptions load;
  // Frames kept before the earliest instant a candidate's sight can lie at (the object's fall
  // into the contact: a drop from 1 m takes 0.45 s) and after the latest (its bounce off it).
  double before_s = 0.45;
  double after_s = 0.3;
  // With a calibration, the sight lies within this of where the offset puts it for a range.
  double calibrated_margin_s = 0.01;
  // Windows whose spans overlap are merged up to this length; a longer run of sounds is cut
  // into windows that overlap by their lead (each window answers for the sounds it holds).
  double max_window_s = 2.0;
  // Audio kept around a window's frames: the onset picker's background before, and room after
  // the last sight for the farthest sound (the range bound and the offset's upper bound).
  double audio_lead_s = 0.15;
  double audio_tail_s = 0.5;
  // A window starting less than this after the last frame read is reached by decoding on
  // (VideoReader::SkipTo); farther, by seeking to the keyframe before it. At 240 fps decoding on
  // is ~0.2 ms a frame, a seek restarts the decoder's threads and decodes from a keyframe.
  double seek_after_s = 3.0;
  void Check() const;
};

// A window of the recording: the frames [video_from_s, video_to_s] are decoded; the events it
// reports are those whose sound lies in [owns_from_s, owns_to_s) (adjacent windows share a
// boundary midway between their candidates, so every sound is answered for once).
struct StreamWindow {
  double video_from_s = 0, video_to_s = 0;
  double owns_from_s = 0, owns_to_s = 0;
  int candidates = 0;
};

// The windows for these candidate onsets (sorted by time): the sight of a sound heard at t lies
// in [t - offset_max - max_range (1/v - 1/c), t - offset_min], offset from the calibration at t
// (within calibrated_margin_s) or the uncalibrated bounds of PipelineOptions.
std::vector<StreamWindow> PlanStreamWindows(const std::vector<AudioCandidate>& candidates,
                                            const PipelineOptions& po, const Calibration& cal,
                                            const Sequence& like, const StreamOptions& so);

struct StreamResult {
  PipelineResult result;  // events on the recording's clocks, frames indexed in the recording
  std::vector<StreamWindow> windows;
  int64_t frames = 0;          // in the recording
  int64_t frames_decoded = 0;  // over all windows (seeks decode from the keyframe before)
  double duration_s = 0;       // the soundtrack's
  cv::Size source_size, analysis_size;
  media::DecodeDamage damage;
  // Where the time went (wall clock, s): the soundtrack and timestamp scan, the candidate scan,
  // the windows' decoding, the pipeline on them.
  double read_s = 0, scan_s = 0, decode_s = 0, pipeline_s = 0;
};

// Runs `pipe` over the recording at `path` window by window. `like` gives what a Sequence
// carries besides frames and audio (temperature, device, material; focal_px and principal_px
// in the source's pixels, scaled here to the analysis size).
StreamResult RunStream(const std::string& path, const Pipeline& pipe, const Calibration& cal,
                       const Sequence& like, const StreamOptions& so = {});

}  // namespace avd::pipeline
