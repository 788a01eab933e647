// avd-synth: a whole synthetic recording session in the raw layout real sessions have (design
// §4) with exact truth: session.json, clips/*.mov, lidar/*.lvx, zed/*_depth.png, truth.json and
// truth/*_masks.json. Deterministic for a seed.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/core/options.h"
#include "libavd/synth/impact_bank.h"
#include "libavd/synth/scene.h"

namespace avd::synth {

struct SynthOptions {
  std::filesystem::path out_dir;
  bool force = false;  // replace an existing out_dir (only ever a previous avd-synth session)
  // Other files the run reads (the --config file): out_dir never lies over them.
  std::vector<std::filesystem::path> also_read;
  int clips = 6;
  uint64_t seed = 1;
  double fps = 240;
  int time_base_den = 600;  // iPhone: 1/600, so 240 fps frames alternate 2 and 3 ticks
  double duration_s = 2.0;
  int width = 1280;
  int height = 720;
  double range_min_m = 2;
  double range_max_m = 65;
  std::vector<std::string> materials = {"wood", "metal", "foam", "rubber", "plastic", "paper"};

  // Camera: the phone's focal length (0: 0.8 × width, a 26 mm-equivalent lens) and a telescope
  // whose zoom keeps the object near target_object_px across, up to max_zoom.
  double focal_px = 0;
  double max_zoom = 16;
  double target_object_px = 36;

  // Exposure and sensor.
  double exposure_s = 1.0 / 480;
  double readout_s = 0;  // rolling shutter top-to-bottom delay; 0 = global shutter
  double noise_sigma = 2.0;
  int crf = 23;
  std::string preset = "superfast";

  // Audio.
  std::string audio_codec = "aac";  // or "pcm" (16-bit), "float"
  int sample_rate_hz = 48000;
  double snr_2m_db =
      40;  // impact peak of a 3 m/s wood hit at 2 m over the noise RMS (10 dB at 65 m)
  double audible_snr_db = 9;  // events whose sound peaks less over the noise are marked inaudible
  // ... measured in the onset detector's band: each event's own sound high-passed here (pipeline
  // OnsetOptions::highpass_hz) against the rest of the track (noise, wind, other impacts still
  // ringing) in the 60 ms before it. 0: broadband against the noise RMS alone (before 2026-12-21).
  double audible_band_hz = 300;
  double wind_share = 0.7;
  bool audio_noise = true;
  double sound_distractor_prob = 0.35;
  double reverb_prob = 0.0;
  double reverb_rt60_s = 0.4;
  double t_hw_min_s = 0.020;
  double t_hw_max_s = 0.060;
  double t_hw_jitter_s = 0.0001;
  // Audio clock drift (issue 17): the audio converter's clock runs this many ppm fast against
  // the video clock while the container stamps its samples at the nominal rate, so a sound heard
  // at t (video clock, from the clip's start) is stamped at t·(1 + ppm·1e-6): each impact's
  // onset is placed there, and truth's t_sound_s says the stamped time (t_sound_undrifted_s the
  // other). 0: none. The sounds themselves are not stretched (30 ppm of a 0.5 s ring: 15 µs).
  double audio_drift_ppm = 0;
  // Impact sounds: empty impacts_dir = the modal synthesis; a folder of FLAC/WAV recordings =
  // each event draws one (impacts_map: material -> file names; unmapped materials draw from
  // every file), its onset truth the first sample over impact_onset_frac of its peak.
  std::string impacts_dir;
  std::map<std::string, std::vector<std::string>> impacts_map;
  double impact_onset_frac = 0.02;
  // The modal sound's attack: 0 = as the contact force alone shapes it (a few samples for hard
  // materials); k > 0 = a raised-cosine rise over k x the material's contact duration (foam 3 ms,
  // metal 0.15 ms), closer to real knocks whose first sound takes 0.1-11 ms to reach half its peak.
  double modal_attack_contacts = 0;

  // Scene.
  double visual_distractor_prob = 0.4;
  int clips_per_anchor = 2;
  double temperature_min_c = 0;
  double temperature_max_c = 35;
  double throw_prob = 0.5;
  double contact_min_frac = 0.35;  // first contact within this share of the clip
  double contact_max_frac = 0.55;
  // Long recordings (issue 17): 0 = each clip one throw (the paper's 40-120 frame sequences);
  // N > 0 = each clip a recording of duration_s with a throw every 60/N s (its first contact
  // jittered within the first third of its slot; its bounces are events too), at the session's
  // anchors in turn, filmed by one fixed camera that sees them all (no per-anchor zoom: the
  // lens is focal_px, the anchors' azimuths kept in view).
  double events_per_minute = 0;
  int anchors = 0;  // anchors in the session; 0: clips / clips_per_anchor (long recordings: 4)
  // Soft contacts: each contact lasts the material's contact duration (foam 3 ms, paper 1.5,
  // rubber 1, hard ones 0.15-0.45 ms), the object squashing on the ground, its centre going on
  // down while its lowest point has stopped (physics.h, TrajectoryParams::contact_s).
  bool soft_contacts = false;

  // Ground-truth sensors.
  double lidar_scan_s = 6.0;  // LidarScanOptions::duration_s
  double lidar_range_noise_m = 0.02;
  bool zed = true;
  double zed_disparity_noise_px = 0.13;

  int jobs = 0;  // clips rendered at once; 0 = one per core
  bool progress = true;

  void Check() const;
};

// The one declaration of the synth.json knobs (core/options.h): key, range, doc, default, flag.
const options::Table<SynthOptions>& SynthOptionTable();
// Sets the options a synth.json config names (validated against schemas/synth-config.schema.json).
void ApplySynthConfig(const nlohmann::json& config, SynthOptions* options);
// The options as a config document (what truth.json records).
nlohmann::json SynthConfigJson(const SynthOptions& options);

struct SessionPlan {
  Rig rig;
  std::vector<Anchor> anchors;
  std::vector<ClipPlan> clips;
  double t_hw_session_s = 0;
  // The recordings the events draw from (null: modal synthesis; EventTruth::recording indexes it).
  std::shared_ptr<const ImpactBank> impacts;
};

// Every random draw of the session, without rendering anything.
SessionPlan PlanSession(const SynthOptions& options);

struct SynthSummary {
  std::filesystem::path out_dir;
  int clips = 0;
  int events = 0;
  double seconds = 0;
};

// Plans, renders and writes the session (into a staging folder renamed at the end).
SynthSummary GenerateSession(const SynthOptions& options);

// COCO run-length encoding (column-major, starting with a run of zeros) of mask > 0.
std::vector<int64_t> CocoRle(const cv::Mat& mask_u8);
// The same for a frame of `size` that is empty but for `roi_mask` placed at `roi`.
std::vector<int64_t> CocoRle(const cv::Mat& roi_mask_u8, const cv::Rect& roi, const cv::Size& size);

}  // namespace avd::synth
