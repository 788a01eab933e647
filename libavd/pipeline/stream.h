// A long recording through the pipeline as a stream (issue 17): minutes of 240 fps video do not
// fit in memory as decoded frames (10 min at 480x270 is 56 GB), and most of them show nothing
// happening. Every event is a sound (paper §IV-A pairs visual turns with later sounds), so the
// soundtrack is scanned first for candidate onsets; around each, the frames in which its sight
// can lie (from the farthest range and the offset's bounds) are decoded by seeking, with the
// audio around them, as one Sequence on the recording's own clocks; the pipeline runs on each
// window and the events are gathered. The soundtrack is decoded, scanned and dropped a block at
// a time as the windows go by: memory holds one window's frames and a few seconds of sound,
// whatever the recording's length.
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
  // into the contact: 72 frames at 240 fps for the track and its pre-contact fit) and after the
  // latest (its bounce off it).
  double before_s = 0.3;
  double after_s = 0.25;
  // With a calibration, the sight lies within this of where the offset puts it for a range.
  double calibrated_margin_s = 0.01;
  // Windows whose spans overlap are merged up to this length; a longer run of sounds is cut
  // into windows that overlap by their lead (each window answers for the sounds it holds). It
  // bounds the memory: two windows' frames (one decoding while the other is analysed) at 240 fps
  // and 480x270 are 2 x 1.5 x 240 x 389 KB = 280 MB. A calibrated window of one sound is 0.8 s
  // (0.3 + 80 m of sound lag 0.235 + 0.02 + 0.25); two bounces 0.3 s apart still join it.
  double max_window_s = 1.5;
  // Audio kept around a window's frames: the onset picker's background before, and room after
  // the last sight for the farthest sound (the range bound and the offset's upper bound).
  double audio_lead_s = 0.15;
  double audio_tail_s = 0.5;
  // A window whose keyframe (the last at or before its start) lies more than this after the
  // last frame read is reached by seeking to that keyframe, which skips decoding the frames
  // before it; else by decoding on (VideoReader::SkipTo, the frames before it dropped
  // unconverted). A seek restarts the decoder's threads; decoding on costs every frame between.
  double seek_gain_s = 0.1;
  // The soundtrack is decoded and scanned for candidates in blocks of this length, each scan
  // with scan_context_s of the track before and after it (the detector's background and the
  // ring it looks for): memory holds a block, a window and the margins, not the track.
  double scan_block_s = 10.0;
  double scan_context_s = 1.0;
  void Check() const;
};

// A window of the recording: the frames [video_from_s, video_to_s] are decoded with the audio
// [audio_from_s, audio_to_s]; the events it reports are those whose sound lies in
// [owns_from_s, owns_to_s): adjacent windows share one boundary, midway between their nearest
// candidates or at the earlier one's audio end if that comes first, so every sound is answered
// for once.
struct StreamWindow {
  double video_from_s = 0, video_to_s = 0;
  double audio_from_s = 0, audio_to_s = 0;
  double owns_from_s = 0, owns_to_s = 0;
  int candidates = 0;
  double last_candidate_s = 0;
};

// The windows, built as candidate onsets arrive in time order: the sight of a sound heard at t
// lies in [t - offset_max - max_range (1/v - 1/c), t - offset_min], the offset from the
// calibration at t (within calibrated_margin_s) or the uncalibrated bounds of PipelineOptions.
// A window is closed (ready) once the next candidate starts another one, once the scan has
// passed where none could join it any more, or at the end.
class StreamWindowPlanner {
 public:
  StreamWindowPlanner(const PipelineOptions& po, const Calibration& cal, const Sequence& like,
                      const StreamOptions& so);
  void Add(const AudioCandidate& c);
  // The soundtrack has been scanned up to t_s: no candidate before it is still to come.
  void ScannedTo(double t_s);
  void Finish();
  // Closed windows not yet taken, in time order.
  std::vector<StreamWindow> TakeClosed();
  // The earliest audio any window still open or not taken needs (+inf: none).
  double EarliestAudioNeeded() const;
  // Where the audio of a window for a candidate at t_s would start.
  double AudioFromFor(double t_s) const;

 private:
  void Span(double t_s, double* from, double* to) const;
  void Close(double owns_to_s);
  const PipelineOptions& po_;
  const Calibration& cal_;
  const Sequence& like_;
  const StreamOptions& so_;
  double lag_max_s_ = 0;
  bool open_ = false;
  StreamWindow current_;
  double next_owns_from_s_ = -1e300;
  std::vector<StreamWindow> closed_;
};

// All the windows of these candidates (sorted by time): StreamWindowPlanner over them.
std::vector<StreamWindow> PlanStreamWindows(const std::vector<AudioCandidate>& candidates,
                                            const PipelineOptions& po, const Calibration& cal,
                                            const Sequence& like, const StreamOptions& so);

struct StreamResult {
  // Events on the recording's clocks, frames indexed in the recording (their masks dropped: the
  // box stays).
  PipelineResult result;
  std::vector<StreamWindow> windows;
  int64_t frames = 0;           // in the recording
  int64_t frames_decoded = 0;   // over all windows (seeks decode from the keyframe before)
  int64_t candidates = 0;       // onsets the soundtrack's scan found
  double duration_s = 0;        // the soundtrack's
  double max_audio_held_s = 0;  // the most soundtrack held at once
  cv::Size source_size, analysis_size;
  media::DecodeDamage damage;
  // Where the time went (wall clock, s): the timestamp table, the soundtrack's decoding and
  // scan, the windows' decoding (on its own thread, beside the pipeline), the pipeline.
  double read_s = 0, scan_s = 0, decode_s = 0, pipeline_s = 0;
};

// The windows RunStream would decode for the recording at `path`, from its soundtrack alone
// (scanned in blocks; no frame is decoded): where its events can be seen. avd-build cuts a long
// recording that lists no takes into these.
std::vector<StreamWindow> PlanRecordingWindows(const std::string& path, const PipelineOptions& po,
                                               const Calibration& cal, const Sequence& like,
                                               const StreamOptions& so = {});

// Runs `pipe` over the recording at `path` window by window. `like` gives what a Sequence
// carries besides frames and audio (temperature, device, material; focal_px and principal_px
// in the source's pixels, scaled here to the analysis size).
StreamResult RunStream(const std::string& path, const Pipeline& pipe, const Calibration& cal,
                       const Sequence& like, const StreamOptions& so = {});

}  // namespace avd::pipeline
