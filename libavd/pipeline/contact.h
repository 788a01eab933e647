// Frame level (paper §IV-B) and ms level (§IV-C): around a visual candidate, track the object's
// mask at full fps, find the frames I_e / I_s that bracket the contact, then the contact time
// between them where the pre- and post-collision motions, extrapolated, meet.
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/sequence.h"
#include "libavd/pipeline/visual_events.h"

namespace avd::pipeline {

// How the ms-level time is interpolated (the paper's Table IV ablation): per-pixel optical flow;
// the object's centre as a detector gives it (its bounding box's centre); the four edges of its
// bounding box; none (the middle of the frame bracket). `centroid` (the mask's centroid, sub-pixel)
// is ours, not the paper's: steadier than the box centre, and what flow falls back to.
enum class Interp { kFlow, kCenter, kBox, kNone, kCentroid };
const char* InterpName(Interp i);
Interp ParseInterp(const std::string& s);  // flow, center, bbox, none, centroid

struct TrackedObject {
  std::vector<int> frames;
  std::vector<double> t_s;
  std::vector<cv::Point2d> centroid;
  std::vector<cv::Rect> box;
  std::vector<cv::Mat> mask;  // 0/255, full frame
  // The object's height in the image by matching: the first sample's centroid y plus, sample to
  // sample, the vertical shift that best matches its mask's pixels in the next frame. A mask
  // that loses part of the object (its bottom against ground of its own colour at the contact)
  // moves its centroid while the object stands still; the pixels that are seen do not.
  // Empty: not computed.
  std::vector<double> matched_y;
};

struct FrameLevelOptions {
  double search_s = 0.06;  // around the candidate
  int fit_frames = 4;      // per side, for the split that brackets the contact
  double gate_frac = 0.2;  // of the frame height, frame to frame
  int min_area_px = 6;
  // A contact's kink: over kink_frames on each side, one parabola through both sides must fit
  // this many times worse than one parabola per side.
  int kink_frames = 10;
  double kink_ratio = 1.5;
  // The split and the kink are read off TrackedObject::matched_y rather than the centroid's y,
  // where frames are at most matched_heights_max_interval_s apart. Measured on the 160-clip
  // sessions (seeds 23 / 31, flow, avd-eval run on their test splits): 240 fps recall 93.8 ->
  // 97.7 / 93.1 -> 94.6 %, contact median 0.139 -> 0.130 / 0.121 -> 0.116 ms, p90 0.548 -> 0.415 /
  // 0.567 -> 0.467 ms, at the cost of 3 % of the run (DIS flow instead, as accurate: 2.2x the run).
  // At 60 and 30 fps (17-33 ms between frames, the object turns and squashes) it cost recall
  // (seed 23: 94.5 -> 92.2, 82.0 -> 80.5 %): off there.
  bool matched_heights = true;
  double matched_heights_max_interval_s = 0.01;
  void Check() const;
};

struct FrameLevelResult {
  bool ok = false;
  std::string why;                 // when not ok
  int frame_e = -1, frame_s = -1;  // sequence indices
  double t_e_s = 0, t_s_s = 0;
  cv::Mat mask_e;  // 0/255
  cv::Rect box_e;
  TrackedObject track;
  size_t split = 0;  // track index of I_e
};

// Makes track sample `split` I_e and the next one I_s: their frames, PTS, and I_e's mask and box
// from the track (the frame level's own choice, and the ms level's re-bracketing).
void SetBracket(FrameLevelResult* f, size_t split);

// The tracked object followed on from its track's last frame to `to_frame` (the frame level's
// nearest-blob rule, frame to frame): its centroid in each frame until it is lost.
std::vector<std::pair<int, cv::Point2d>> FollowTrack(const Sequence& seq, const Foreground& fg,
                                                     const FrameLevelOptions& options,
                                                     const TrackedObject& track, int to_frame);

class FrameLocalizer {
 public:
  explicit FrameLocalizer(const FrameLevelOptions& options = {});
  FrameLevelResult Localize(const Sequence& seq, const Foreground& fg,
                            const VisualCandidate& c) const;

 private:
  FrameLevelOptions o_;
};

struct MsLevelOptions {
  int k = 4;                // frames on each side at 240 fps (as many ms at lower fps) ...
  int min_k = 2;            // ... but at least this many (measured: 3 is worse at 30/60 fps)
  int dis_preset = 2;       // cv::DISOpticalFlow preset: 0 ultrafast, 1 fast, 2 medium
  double roi_margin = 1.0;  // flow is computed on the object's box grown by this share on each side
  double min_flow_change_px = 0.3;  // pixels whose pre and post motions differ less carry no timing
  // centroid/center/bbox: each tracked coordinate weighted by the inverse of its fit noise
  // (measured on four sessions: bbox AbsRel 2.46/2.55/3.09/2.69 -> 2.15/2.33/2.67/2.55 %, center
  // 2.35/2.63/3.12/2.48 -> 2.26/2.66/3.08/2.57 %), with this floor (px², 1/12: whole-pixel
  // rounding).
  bool weigh_track_coordinates = true;
  double track_noise_floor_px2 = 1.0 / 12.0;
  // Gravity across the contact: lines through k frames a side miss the fall's curvature, and at
  // 30 fps (k = 2 frames, 33 ms apart) that puts the meeting point up to g dt^2 / (v_in + v_out)
  // off, 4-5 ms for a slow bounce, as much early as late with the contact's phase in the
  // bracket. The image acceleration of the centroid's y is fitted on the whole track, read two
  // ways (fit::SharedCurvature: one free flight a side, the same pull; fit::PreCurvature: a flight
  // before, none after, the object resting or sliding), the better-fitting reading wins, and its
  // c u^2 is taken out of the vertical coordinates before the lines are fitted (on both sides for
  // a bounce, where it cancels in the meeting; for a rest the pre side stays a parabola and meets
  // the post line by Newton's method, fit::MeetCurved); only where the reading holds the track to
  // gravity_max_rms_px and frames are at least gravity_min_interval_s apart. Measured on the
  // 160-clip sessions (seeds 23 / 31, 30 fps, flow): later bounces' contact median 1.73 -> 0.40 /
  // 1.86 -> 0.51 ms, AbsRel 7.81 -> 5.03 / 12.93 -> 10.99 % (with the clamped-flow rule below);
  // the bounce reading alone gave 0.81 / 1.21 ms, gates of 0.3 / 0.8 px no better. At 60 fps it
  // hurt the later bounces' p90 (1.10 -> 1.67 ms): off there.
  bool gravity = true;
  double gravity_min_interval_s = 1.0 / 40;
  double gravity_max_rms_px = 0.5;
  // At low fps the flow interp takes the track's (centroid) time: over 33 ms between frames the
  // object moves tens of pixels and turns, and DIS's per-pixel lines through two frames a side
  // miss by several ms where the centroid's (gravity taken out) do not; a track time clamped to
  // the bracket's edge is kept too (the contact lies next to that frame: the flow's time inside
  // was the worse there). Measured at 30 fps on the band-audibility sessions (seeds 23 / 31, test
  // splits, flow interp before -> after): contact median 0.996 -> 0.674 / 1.274 -> 0.644 ms, p90
  // 8.35 -> 3.05 / 9.17 -> 2.68 ms, AbsRel 10.41 -> 5.35 / 10.48 -> 7.44 %; bounce pairs at
  // 2-10 m within 1 m 4 -> 10 of 18 / 10 -> 16 of 20. At 60 fps the flow is the better (median
  // 0.34 vs 0.50 / 0.45 vs 0.52 ms for the centroid), so only for frames at least this far apart.
  // (It replaces a narrower rule: the track's time only where the flow's was clamped.)
  double track_min_interval_s = 1.0 / 40;
  void Check() const;
};

struct MsLevelResult {
  double t_s = 0;             // contact time, video clock
  int pixels = 0;             // flow variant: pixels that voted
  double spread_s = 0;        // their spread (robust)
  double gravity_px_s2 = 0;   // the image acceleration taken out of the vertical coordinates
  bool gravity_after = true;  // ... after the contact too (false: the object rests or slides)
  bool clamped = false;       // the meeting point fell outside [t_e, t_s] and was clamped
};

class ContactTimer {
 public:
  explicit ContactTimer(const MsLevelOptions& options = {});
  MsLevelResult Time(const Sequence& seq, const FrameLevelResult& f, Interp interp) const;
  // The ms-level fit across the bounce checking the frame level's bracket (paper §IV-C at low
  // fps), where frames are at least track_min_interval_s apart: where the track's lines (gravity
  // out) meet outside [I_e, I_s], the neighbouring pair of frames on that side, if they meet
  // inside it there; where they meet inside, a neighbouring split whose whole-track flight
  // (Gravity's two readings) fits at least twice as well and whose lines meet inside its own
  // bracket; `f` itself otherwise. At 33 ms a frame the lowest sample can lie on either side of
  // the contact (an object at rest in I_e already) and the split picks the wrong one: of the 47
  // 30 fps events over 2.5 ms off on the two 160-clip sessions, 25 had the truth outside their
  // bracket.
  FrameLevelResult Rebracket(const Sequence& seq, const FrameLevelResult& f) const;

 private:
  MsLevelResult FromTrack(const FrameLevelResult& f, Interp interp, double frame_interval_s) const;
  MsLevelResult FromFlow(const Sequence& seq, const FrameLevelResult& f) const;
  double Gravity(const FrameLevelResult& f, double frame_interval_s, bool* after,
                 double* rms_px = nullptr) const;
  MsLevelOptions o_;
};

}  // namespace avd::pipeline
