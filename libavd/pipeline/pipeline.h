// The coarse-to-fine FBDepth pipeline (paper §IV): event level (visual turns paired with later
// sounds), frame level (I_e, I_s), ms level (the contact time), audio onset, depth.
#pragma once

#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/pipeline/audio_onset.h"
#include "libavd/pipeline/contact.h"
#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/models.h"
#include "libavd/pipeline/sequence.h"
#include "libavd/pipeline/visual_events.h"

namespace avd::pipeline {

// t_hw per device (and per material when the calibration learned one), from avd-eval calibrate.
struct Calibration {
  double t_hw_s = 0.0;
  bool calibrated = false;
  std::map<std::string, double> device_t_hw_s;
  std::map<std::string, double> material_offset_s;  // added to the device's t_hw
  // How late the onset picker is per material (learned where a train split has exact truth:
  // soft contacts rise slowly, so their first instants hide in the noise). Subtracted from
  // every audio onset.
  std::map<std::string, double> onset_delay_s;
  // Audio clock drift (issue 17): the audio clock gains drift_ppm·1e-6 s a second against the
  // video clock from t_ref_s (the recording's clocks), per device where known; the offset at
  // time t is For() + drift·(t − t_ref): t_audio' = t_audio − t_hw − drift·(t − t_ref). 0: none.
  double drift_ppm = 0;
  double t_ref_s = 0;
  std::map<std::string, double> device_drift_ppm;
  double For(const std::string& device, const std::string& material) const;
  double DriftPpm(const std::string& device) const;
  // The offset at video time t_s: For() plus the drift since t_ref_s.
  double OffsetAt(const std::string& device, const std::string& material, double t_s) const;
  double OnsetDelay(const std::string& material) const;
  nlohmann::json ToJson() const;
  static Calibration FromJson(const nlohmann::json& j);  // schemas/calibration.schema.json
};

struct PipelineOptions {
  ForegroundOptions foreground;
  VisualEventOptions visual;
  FrameLevelOptions frame;
  MsLevelOptions ms;
  OnsetOptions onset;
  Interp interp = Interp::kFlow;
  double min_range_m = 0.5;
  double max_range_m = 80.0;
  // Where the sequence knows its focal length (Sequence::focal_px), the object's apparent size at
  // I_e narrows [min_range_m, max_range_m] to the ranges at which something this size or smaller
  // (down to object_size_min_m) looks that large: a ball a few metres away does not hear a knock
  // from 80 m. The sizes span what is thrown by hand (paper Fig. 3: 24 objects, balls to boxes),
  // with room for a box's diagonal and a blurred mask. object_size_max_m 0: off.
  double object_size_min_m = 0.02;
  double object_size_max_m = 0.6;
  // Without a calibration the sound may come this early or late against the light.
  double uncalibrated_t_hw_min_s = -0.05;
  double uncalibrated_t_hw_max_s = 0.15;
  double readout_s = 0.0;  // rolling shutter (top to bottom); 0: global
  // Bounces of one object (turns of one visual track) land close together, so their ranges
  // agree: a sound that puts one more than this share (+ 1 m, + one frame of sound travel: the
  // coarse ranges use the bracket's middle) away from the range that explains most of the
  // track's bounces is a wrong pick (a knock, a clap, another impact); the sound is
  // looked for again around the expected arrival, and the turn is dropped when none is there.
  // 0: off.
  double bounce_range_tolerance = 0.1;
  // Threads within one sequence: the background's median, the visual detector's looks (masks
  // and flow) and the turns' localisation, each side by side (the same results and notes, in
  // the same order, either way). 1 where sequences already run in parallel (avd-eval run); 0:
  // one per hardware thread (avd-eval clip, one clip on its own).
  int threads = 1;
  void Check() const;
};

struct Event {
  double t_video_s = 0;
  double t_audio_s = 0;
  double range_m = 0;
  int frame_e = -1, frame_s = -1;
  cv::Rect bbox;  // at I_e
  cv::Mat mask;   // 0/255 at I_e
  double confidence = 0;
  double t_hw_s = 0;
  // Of t_hw_s: the audio clock's drift since the calibration's t_ref, drift·(t_video − t_ref)
  // (0 without a drift): the report shows the ranges with and without it (issue 17).
  double drift_s = 0;
  double audio_strength_db = 0;
  int flow_pixels = 0;
  Interp interp = Interp::kFlow;
};

struct PipelineResult {
  std::vector<Event> events;
  int visual_candidates = 0;
  int audio_candidates = 0;
  std::vector<std::string> notes;  // candidates dropped and why
};

class Pipeline {
 public:
  explicit Pipeline(const PipelineOptions& options = {});
  PipelineResult Run(const Sequence& seq, const Calibration& calibration) const;
  // The same for several interpolations at once (the event and frame levels run once).
  std::map<Interp, PipelineResult> RunAll(const Sequence& seq, const Calibration& calibration,
                                          const std::vector<Interp>& interps) const;
  // The event level by a learned model (MAVNet, paper §IV-A) instead of the timing-only pairing
  // of turns and sounds: the sequence is scanned in the model's windows; every sound in a run of
  // windows it rates relevant is an event candidate, with the model's relevance for it and its
  // object (the masks of the windows that hold the onset); the sounds are given to visual turns
  // (frame level as in Run) whose sound window holds them, all at once, by how near the model's
  // object passes the turn's object, the relevance and time order (docs/models.md). The frame
  // and ms levels and the range are the physics pipeline's.
  std::map<Interp, PipelineResult> RunAllWithEventModel(const Sequence& seq,
                                                        const Calibration& calibration,
                                                        const std::vector<Interp>& interps,
                                                        const EventModel& model,
                                                        const EventScanOptions& scan = {}) const;
  const PipelineOptions& options() const { return o_; }

 private:
  std::map<Interp, PipelineResult> RunStages(const Sequence& seq, const Calibration& calibration,
                                             const std::vector<Interp>& interps,
                                             const EventModel* model,
                                             const EventScanOptions* scan) const;
  PipelineOptions o_;
};

}  // namespace avd::pipeline
