// The sound of a clip: each contact's impact (modal synthesis driven by a half-sine contact
// force, evaluated in closed form at the exact arrival time, so the delay is sub-sample exact),
// attenuated as 1/r with more loss at high frequencies, plus wind and background noise, optional
// distracting transients and a reverberant tail.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "libavd/synth/catalogue.h"
#include "libavd/synth/impact_bank.h"
#include "libavd/synth/scene.h"

namespace avd::synth {

struct ImpactParams {
  const MaterialSpec* material = nullptr;
  double size_m = 0.1;  // frequencies scale with 1 / size
  double impact_speed_m_s = 3.0;
  double range_m = 1.0;
  double t_arrival_s = 0.0;  // audio clock: the first instant of sound
  bool air_absorption = true;
  uint64_t seed = 1;  // the contact noise
  // Modal sounds: a raised-cosine rise over this many contact durations (0: the pulse alone).
  double attack_contacts = 0;
  // A recording instead of the modal synthesis: its onset sample lands at t_arrival_s.
  const RecordedImpact* recording = nullptr;
};

// Peak amplitude the impact has at `range_m` (1/r from its level at 1 m).
double ImpactPeak(const ImpactParams& p);

// Adds the impact to `out` (mono at `rate_hz`, out[0] at time t0_s). Modal: nothing is added
// before t_arrival_s, the first non-zero sample is the first one at or after it. Recorded: the
// recording's onset sample (its onset truth) lands at t_arrival_s, its quieter lead-in before.
// Returns the peak added.
double AddImpact(const ImpactParams& p, int rate_hz, double t0_s, std::vector<float>* out);

struct ClipAudioOptions {
  int rate_hz = 48000;
  bool noise = true;        // wind + background
  bool distractors = true;  // the plan's distracting transients
  bool reverb = true;       // when the plan asks for it
  bool air_absorption = true;
  const ImpactBank* impacts = nullptr;  // the recordings events draw from (EventTruth::recording)
  double modal_attack_contacts = 0;
  // The band each event's audibility is measured in (EventTruth::band_snr_db): the onset
  // detector's high-pass (pipeline OnsetOptions::highpass_hz). 0: not measured.
  double band_hz = 0;
};

// The whole soundtrack of a clip (audio clock from 0), with each event's recorded peak level
// (and, with options.band_hz, its band SNR) written back into `clip->events`.
std::vector<float> RenderClipAudio(ClipPlan* clip, const ClipAudioOptions& options);

// The same track a block of block_s at a time, handed to `sink` in order (a long recording's
// soundtrack never whole in memory): each sound rendered whole into its own span and mixed
// into the blocks it overlaps, the noise drawn in the same sequence (its level from a first
// pass over the track), each event's band SNR measured once the blocks hold its span; the
// reverberator runs on from block to block (its combs and all-passes keep their history).
void RenderClipAudioBlocks(ClipPlan* clip, const ClipAudioOptions& options, double block_s,
                           const std::function<void(const std::vector<float>&)>& sink);

}  // namespace avd::synth
