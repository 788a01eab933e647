// The plan of a synthetic session: the rig, the anchors with their lidar markers, and for each
// clip every random draw (object, throw, camera aim and zoom, distractors, noise levels), so that
// rendering is a pure function of the plan.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "libavd/synth/camera.h"
#include "libavd/synth/catalogue.h"
#include "libavd/synth/physics.h"

namespace avd::synth {

// A retro-reflective board standing on the ground behind an anchor, facing the rig: what the
// lidar finds (design §4) and what the camera sees behind the object.
struct Marker {
  Eigen::Vector3d center_m;  // centre of the board
  Eigen::Vector3d normal;    // horizontal, towards the rig
  double width_m = 0.5;
  double height_m = 0.5;
};

struct Anchor {
  std::string id;
  Eigen::Vector3d contact_point_m;  // on the ground, where objects land
  Marker marker;
  Eigen::Vector3d hint_m;  // what a person notes in the manifest: the marker, roughly
};

struct Rig {
  double lidar_height_m = 1.35;                 // ground is z = -lidar_height_m
  Eigen::Vector3d phone_m{0.05, -0.10, -0.15};  // phone camera centre in the lidar frame
  Eigen::Vector3d zed_m{0.02, 0.15, -0.10};     // ZED left camera centre
  double zed_baseline_m = 0.12;
  Camera zed;  // pose and intrinsics (HD720)
  double ground_z() const { return -lidar_height_m; }
};

enum class VisualDistractor { kNone, kWalker, kBranch };

struct SoundDistractor {
  double t_s = 0;        // on the audio clock
  std::string kind;      // "clap" or "knock"
  double level = 0;      // peak amplitude
  std::string material;  // for knocks
};

struct EventTruth {
  int index = 0;
  double t_contact_s = 0;          // video clock
  double t_sound_s = 0;            // audio clock: t_contact + range·(1/v − 1/c) + t_hw, drifted
  double t_sound_undrifted_s = 0;  // the same before the audio clock's drift
  double range_m = 0;              // phone camera centre to the contact point
  double depth_m = 0;              // z of the contact point in the camera frame
  Eigen::Vector3d point_m;         // contact point, lidar frame
  double impact_speed_m_s = 0;
  bool comes_to_rest = false;
  int frame_e = -1;         // last frame (by PTS) before the contact
  int frame_s = -1;         // first frame after it
  double peak_level = 0;    // peak amplitude of its sound as recorded
  uint64_t sound_seed = 0;  // the seed of its contact noise (ImpactParams::seed), drawn at render
  int recording = -1;       // the bank's recording it sounds like (-1: modal synthesis)
  // Its own sound's peak, high-passed at the onset detector's band, over the RMS of everything
  // else in the track (noise, wind, earlier impacts still ringing, distractors) in the same band
  // over the 60 ms before it (dB; NaN: not measured). Set at render (ClipAudioOptions::band_hz).
  double band_snr_db = std::numeric_limits<double>::quiet_NaN();
  // How long after its onset truth its own sound, in the same band, first stands as loud as that
  // RMS over 0.5 ms (s; NaN: not measured or never): a bound on how early any detector listening
  // in that band can hear it. 0 for a modal hit; milliseconds for a recorded lead-in at range.
  double band_audible_lag_s = std::numeric_limits<double>::quiet_NaN();
  int take = -1;  // the long recording's throw it belongs to (ClipPlan::takes); -1: the clip's own
};

// One throw of a long recording (SynthOptions::events_per_minute): its own object, material and
// anchor, in the scene from its trajectory's release until t_end_s, when a hand nobody sees
// takes it away before the next throw.
struct Take {
  const ObjectSpec* object = nullptr;
  const MaterialSpec* material = nullptr;
  int anchor = 0;
  Trajectory trajectory;
  double t_end_s = 0;
  // Its window in the recording (session.json's clip "takes", the sequence avd-build cuts):
  // frames, inclusive, from 0.1 s before the release to 0.3 s after its last sound is heard,
  // within its slot.
  int frame_from = -1, frame_to = -1;
  bool Present(double t_s) const { return trajectory.Present(t_s) && t_s < t_end_s; }
};

struct ClipPlan {
  int index = 0;
  std::string id;  // "clip_000"
  const ObjectSpec* object = nullptr;
  const MaterialSpec* material = nullptr;
  int anchor = 0;
  double temperature_c = 20;
  double speed_of_sound_m_s = 343.2;
  double t_hw_s = 0.04;
  double duration_s = 2.0;

  Camera camera;
  double zoom = 1.0;
  int64_t time_base_den = 600;
  std::vector<int64_t> frame_ticks;  // PTS in 1/time_base_den
  double exposure_s = 1.0 / 480;
  double readout_s = 0.0;  // rolling shutter: top-to-bottom row delay; 0 = global
  double noise_sigma = 2.0;

  Trajectory trajectory;
  std::vector<EventTruth> events;
  // A long recording's throws, one after another (sorted, none overlapping the next); empty: the
  // clip is one throw, of `object` along `trajectory` at `anchor` (the paper's sequences).
  std::vector<Take> takes;

  VisualDistractor visual = VisualDistractor::kNone;
  double visual_side = 1.0;  // -1 left, +1 right
  double visual_phase = 0;
  double visual_scale = 0.4;

  std::vector<SoundDistractor> sounds;
  double noise_rms = 0.005;
  double wind_share = 0.7;
  bool reverb = false;
  double reverb_rt60_s = 0.4;

  uint64_t texture_seed = 1;
  uint64_t noise_seed = 2;
  uint64_t audio_seed = 3;

  double FramePts(size_t i) const { return static_cast<double>(frame_ticks[i]) / time_base_den; }
  // What sounded in event `e`: its take's object and material, or the clip's own.
  const ObjectSpec& ObjectOf(const EventTruth& e) const {
    return e.take >= 0 ? *takes[static_cast<size_t>(e.take)].object : *object;
  }
  const MaterialSpec& MaterialOf(const EventTruth& e) const {
    return e.take >= 0 ? *takes[static_cast<size_t>(e.take)].material : *material;
  }
  int AnchorOf(const EventTruth& e) const {
    return e.take >= 0 ? takes[static_cast<size_t>(e.take)].anchor : anchor;
  }
};

}  // namespace avd::synth
