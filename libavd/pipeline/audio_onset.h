// Audio onsets (paper §IV-D, pipeline stage 4): candidate impacts on the 48 kHz track, and the
// impact's onset refined to the sample inside the physical window after the visual contact.
#pragma once

#include <cstddef>
#include <vector>

#include "libavd/core/filters.h"

namespace avd::pipeline {

struct AudioCandidate {
  double t_s = 0;          // coarse onset (audio clock)
  double strength_db = 0;  // energy jump over the preceding background
};

struct OnsetOptions {
  double highpass_hz = 300;  // below: wind
  double hop_ms = 0.5;       // energy frames
  double window_ms = 1.0;
  double background_ms = 60;    // level before a candidate is measured over this span
  double min_jump_db = 9;       // a candidate rises this far over the background
  double refractory_ms = 25;    // one candidate per impact: later jumps inside this are its tail
  double window_jump_db = 4.5;  // inside a physical window the sound is expected: a lower bar
  double strong_margin_db = 6;  // the sound is the earliest jump within this of the strongest,
  double sure_jump_db = 12;     // or the earliest this loud (a louder knock may follow it);
  double strong_share = 0.5;    // near the strongest is also this share as far over the bar
  bool skip_open_tail =
      true;             // an excursion already under way when the window opens is not its onset
  double ring_ms = 10;  // a collision still rings this long after its peak ...
  double ring_min_db = -18;       // ... at least this loud against the peak (a clap does not)
  double ring_test_min_db = 18;   // the test needs a jump this loud to be measurable
  double detect_window_ms = 2.0;  // energy frames for the windowed detection (steadier in noise)
  double refine_before_ms = 8;
  double refine_after_ms = 4;
  double aic_highpass_hz = 300;  // above the wind; the impact's modes and click stay
  double pre_echo_db = 12;  // a pick followed by a transient this much louder is an AAC pre-echo
  // Prediction-error (AR) whitening fitted on the background just before the window: a ringing
  // earlier impact (a sum of decaying modes) and coloured noise are predictable, a new impact
  // is not (the AR-AIC picker of seismology). 0: off.
  // Whitening flattens soft, low-pitched impacts along with the noise, so by default it is only
  // the second try when the plain detection hears nothing (a bounce under a metal ring).
  int whiten_order = 0;
  int whiten_fallback_order = 16;
  // ... and the first try where the last ring_span_ms before the window fall by this much from
  // their first half to their second (a ring decaying; ambient noise is steady): the plain energy
  // split of a sound that rides on an earlier impact's ring lands as often in the ring's beats
  // (Pipeline.TwoObjectsEachGetTheirOwnSound: a metal hit 5 dB over a wooden one's ring, picked
  // 7.5 ms early). 0: never first. No change on the benchmark sessions' figures.
  double ring_whiten_decay_db = 2;
  double ring_span_ms = 20;
  double whiten_fit_ms = 40;
  // Last try when nothing is heard: octave bands from band_lowest_hz up, each window's level
  // against its own octave's past (median, MAD); band_z spreads over it is a sound (0: off).
  // Measured on 700 windows of 50 ms of synthetic ambient noise: 0.3 % cross 9, 0.7 % cross 8.
  // First arrival: a real knock's first sound is tens of dB under its peak and takes 0.1-10 ms
  // and more to build up (recorded impacts, docs/pipeline.md "Onsets on real attacks"), so the
  // AIC split finds the energy rise, not the arrival. From the pick, walk back while the level
  // of arrival_window_ms frames stays arrival_margin_db over the background's
  // arrival_bg_percentile level (dips of up to arrival_gap_ms allowed), at most arrival_back_ms;
  // the onset is then split again by AIC where that sound emerges. false: the pick as it was.
  bool first_arrival = true;
  double arrival_window_ms = 0.5;
  double arrival_back_ms = 20;
  double arrival_gap_ms = 0.75;
  double arrival_margin_db = 3;
  double arrival_bg_percentile = 98;
  double arrival_step_db = 10;  // a step this sharp at the pick is the onset (past a pre-echo)
  double band_z = 9;
  double band_lowest_hz = 600;
  double band_window_ms = 6;
  void Check() const;
};

struct Onset {
  double t_s = 0;         // first sample of the impact (audio clock)
  double confidence = 0;  // 0..1 from the energy jump
  double strength_db = 0;
};

class OnsetDetector {
 public:
  explicit OnsetDetector(const OnsetOptions& options = {});

  // Candidates over the whole track (t0_s: time of audio[0]).
  std::vector<AudioCandidate> Candidates(const std::vector<float>& audio, int rate_hz,
                                         double t0_s) const;

  // The first impact inside [window_begin_s, window_end_s]. Every excursion of the high-passed
  // energy (2 and 6 ms windows) over window_jump_db above its own past 60 ms is a candidate;
  // those that do not ring are claps; the sound is the earliest that is near the strongest
  // (within strong_margin_db, and strong_share as far over the bar) or sure_jump_db loud in its
  // own right, refined to the sample with an AIC picker (and an AAC pre-echo re-split). When
  // nothing is heard: again on the AR-whitened signal, then in octave bands (DetectInBands,
  // confidence <= 0.2). confidence 0 when nothing is there.
  const OnsetOptions& options() const { return o_; }
  Onset Detect(const std::vector<float>& audio, int rate_hz, double t0_s, double window_begin_s,
               double window_end_s) const;

 private:
  Onset DetectWith(const std::vector<float>& audio, int rate_hz, double t0_s, double window_begin_s,
                   double window_end_s, int whiten_order) const;
  Onset DetectInBands(const std::vector<float>& audio, int rate_hz, double t0_s,
                      double window_begin_s, double window_end_s) const;
  OnsetOptions o_;
};

// The prediction-error filter [1, a1..ap] of an order-p AR model of x (Levinson-Durbin on the
// Hann-windowed autocorrelation); {1} when x is too short or silent.
std::vector<double> PredictionErrorFilter(const double* x, std::size_t n, int order);

// The Butterworth filters (libavd/core/filters.h), as the detector and its callers name them.
using avd::BandPass;
using avd::HighPass;

}  // namespace avd::pipeline
