// The audio onset (pipeline/audio_onset.cc) on impacts with known arrival: fractional samples,
// windows, knocks, tails, buried hits, bounces, options.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "libavd/core/error.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/rng.h"
#include "pipeline/pipeline_support.h"

namespace avd::pipeline {
namespace {
using test_helpers::Impact;
using test_helpers::kRate;
using test_helpers::kWeakPeakRatio;
using test_helpers::Noise;

TEST(Onset, ImpactAtAFractionalSample) {
  // Impacts whose first instant lies between samples. With little noise the pick is the first
  // sample at or after that instant; under noise 30 dB below the peak the first instants of the
  // rise are hidden and the pick is a few samples late (never early): the per-material delay
  // that avd-eval calibrate learns.
  OnsetDetector det;
  for (const char* material : {"wood", "metal", "plastic"}) {
    for (double frac : {0.13, 0.5, 0.87}) {
      for (double snr_db : {60.0, 30.0}) {
        const double t_on = 0.25 + (1000.0 + frac) / kRate;
        std::vector<float> x = Noise(kRate / 2, 1.0, 7);
        synth::ImpactParams p = Impact(material, t_on, 4.0);
        const double peak = synth::ImpactPeak(p);
        for (float& v : x) v = static_cast<float>(v * peak / std::pow(10.0, snr_db / 20));
        synth::AddImpact(p, kRate, 0.0, &x);
        const Onset on = det.Detect(x, kRate, 0.0, 0.2, 0.4);
        ASSERT_GT(on.confidence, 0.0) << material;
        const double late_samples = (on.t_s - t_on) * kRate;
        if (snr_db >= 60) {
          EXPECT_GT(late_samples, 0.0) << material << " frac " << frac;
          EXPECT_LT(late_samples, 1.0) << material << " frac " << frac;
        } else {
          EXPECT_GT(late_samples, -1.0) << material << " frac " << frac;
          EXPECT_LT(late_samples, 0.15e-3 * kRate) << material << " frac " << frac;
        }
      }
    }
  }
}

TEST(Onset, TimeBaseOfTheTrackIsHonoured) {
  // The same impact on a track starting at t0 = 12.5 s: times come back on the audio clock.
  OnsetDetector det;
  std::vector<float> x = Noise(kRate / 2, 1e-4, 3);
  synth::AddImpact(Impact("wood", 12.5 + 0.2, 3.0), kRate, 12.5, &x);
  const Onset on = det.Detect(x, kRate, 12.5, 12.65, 12.9);
  EXPECT_NEAR(on.t_s, 12.7, 1.5 / kRate);
}

TEST(Onset, NothingInAWindowOfNoise) {
  OnsetDetector det;
  const std::vector<float> x = Noise(kRate, 0.01, 11);
  EXPECT_EQ(det.Detect(x, kRate, 0.0, 0.2, 0.6).confidence, 0.0);
}

TEST(Onset, WindowExcludesEarlierSounds) {
  // Two impacts; a window opening after the first returns the second.
  OnsetDetector det;
  std::vector<float> x = Noise(kRate, 1e-4, 5);
  synth::AddImpact(Impact("wood", 0.2, 3.0), kRate, 0.0, &x);
  synth::AddImpact(Impact("wood", 0.55, 6.0), kRate, 0.0, &x);
  EXPECT_NEAR(det.Detect(x, kRate, 0.0, 0.15, 0.5).t_s, 0.2, 2.0 / kRate);
  EXPECT_NEAR(det.Detect(x, kRate, 0.0, 0.45, 0.8).t_s, 0.55, 2.0 / kRate);
}

TEST(Onset, AnUnmistakableImpactBeforeALouderKnockIsTheSound) {
  // A far impact, clear of the noise, then a knock near the phone 20 dB louder, both inside the
  // physical window. Earliest-near-the-strongest alone would take the knock; an impact this far
  // over its background is the sound whatever follows.
  std::vector<float> x = Noise(kRate, 2e-4, 13);
  synth::ImpactParams far = Impact("wood", 0.25 + 0.4 / kRate, 40.0);
  synth::AddImpact(far, kRate, 0.0, &x);
  synth::ImpactParams knock = Impact("plastic", 0.43, 3.0);
  knock.seed = 4;
  synth::AddImpact(knock, kRate, 0.0, &x);
  ASSERT_GT(synth::ImpactPeak(knock), 9 * synth::ImpactPeak(far));
  const Onset on = OnsetDetector().Detect(x, kRate, 0.0, 0.2, 0.5);
  ASSERT_GT(on.confidence, 0.0);
  EXPECT_GT(on.t_s, far.t_arrival_s - 1.0 / kRate);  // under noise a few samples late, never early
  EXPECT_LT(on.t_s, far.t_arrival_s + 0.15e-3);
  OnsetOptions margin_only;
  margin_only.sure_jump_db = 1e9;
  EXPECT_NEAR(OnsetDetector(margin_only).Detect(x, kRate, 0.0, 0.2, 0.5).t_s, knock.t_arrival_s,
              3.0 / kRate)
      << "the test's knock must be loud enough to win on the margin alone";
}

TEST(Onset, ASoundStillRingingAsTheWindowOpensIsNotItsOnset) {
  // A knock 3 m from the phone still rings (paper: 10 ms modes) as the window opens 15 ms after
  // it; the impact 10 m away arrives 25 ms into the window, before the knock has died out.
  std::vector<float> x = Noise(kRate / 2, 1.0, 23);
  const double peak_10m = synth::ImpactPeak(Impact("wood", 0.0, 10.0));
  for (float& v : x) v = static_cast<float>(v * peak_10m * 0.02);
  synth::ImpactParams knock = Impact("paper", 0.100, 3.0);
  knock.seed = 4;
  synth::AddImpact(knock, kRate, 0.0, &x);
  synth::AddImpact(Impact("wood", 0.140, 10.0), kRate, 0.0, &x);
  EXPECT_NEAR(OnsetDetector().Detect(x, kRate, 0.0, 0.115, 0.2).t_s, 0.140, 0.2e-3);
  OnsetOptions o;
  o.skip_open_tail = false;
  EXPECT_LT(OnsetDetector(o).Detect(x, kRate, 0.0, 0.115, 0.2).t_s, 0.135)
      << "the tail's excursion, open at the window's start, taken";
}

TEST(Onset, ABareNoiseCrossingBeforeAWeakImpactIsNotTheSound) {
  // A weak impact (about 10 dB over its background) with, 40 ms before it, a faint one that
  // barely crosses the bar (about 3.7 dB over its background on the 6 ms scale, whose bar is
  // 2.5 dB): within 6 dB of the strongest's margin, but not half as far over the bar. Noise
  // crosses the bar like that all the time; the weak impact is the sound.
  auto clip = [&](bool faint, bool weak) {
    std::vector<float> x = Noise(kRate, 1.0, 17);
    const double peak_10m = synth::ImpactPeak(Impact("wood", 0.0, 10.0));
    for (float& v : x) v = static_cast<float>(v * peak_10m * 0.05);
    if (faint)
      synth::AddImpact(Impact("wood", 0.26, 10.0 / 0.1), kRate, 0.0, &x);  // 10 % of its peak
    if (weak) {
      synth::ImpactParams b = Impact("wood", 0.30, 10.0 / 0.25);
      b.seed = 3;
      synth::AddImpact(b, kRate, 0.0, &x);
    }
    return x;
  };
  const OnsetDetector det;
  const Onset faint = det.Detect(clip(true, false), kRate, 0.0, 0.2, 0.4);
  const Onset weak = det.Detect(clip(false, true), kRate, 0.0, 0.2, 0.4);
  // The case as described (a detector change that moves these needs the test redone).
  ASSERT_GT(faint.strength_db, 2.5);
  ASSERT_LT(faint.strength_db, 4.5);
  ASSERT_GT(weak.strength_db, 9.0);
  ASSERT_LT(weak.strength_db, 10.5);
  const std::vector<float> both = clip(true, true);
  EXPECT_NEAR(det.Detect(both, kRate, 0.0, 0.2, 0.4).t_s, weak.t_s, 2.0 / kRate);
  OnsetOptions margin_only;
  margin_only.strong_share = 0;
  EXPECT_NEAR(OnsetDetector(margin_only).Detect(both, kRate, 0.0, 0.2, 0.4).t_s, faint.t_s,
              2.0 / kRate)
      << "on the margin alone the faint crossing is taken";
}

TEST(Onset, WeakImpactsAreHeardInTheirOctaves) {
  // Wooden hits whose modes (600 Hz to 4 kHz) lie under white noise as loud as their peak,
  // whole band: broadband they barely jump, in their octaves they do. Over twelve noise
  // realisations (one is luck either way), the octave bands hear more of them than broadband
  // alone; a hit heard there is late by the band-pass's delay and the slow rise of a weak mode
  // out of the noise (a few ms), never early, and the same noise without a hit stays silent.
  const synth::ImpactParams ref = Impact("wood", 0.0, 10.0);
  const double peak_ratio = kWeakPeakRatio;
  OnsetOptions broadband_only;
  broadband_only.band_z = 0;
  int heard_broadband = 0, heard_banded = 0;
  for (uint32_t seed = 100; seed < 112; ++seed) {
    std::vector<float> x = Noise(kRate, 1.0, seed);
    for (float& v : x) v = static_cast<float>(v * synth::ImpactPeak(ref));
    const std::vector<float> quiet = x;
    synth::ImpactParams hit = Impact("wood", 0.3 + 0.25 / kRate, 10.0 / peak_ratio);
    hit.seed = seed;
    synth::AddImpact(hit, kRate, 0.0, &x);
    const Onset broadband = OnsetDetector(broadband_only).Detect(x, kRate, 0.0, 0.2, 0.45);
    const Onset on = OnsetDetector().Detect(x, kRate, 0.0, 0.2, 0.45);
    heard_broadband += broadband.confidence > 0;
    heard_banded += on.confidence > 0;
    if (on.confidence > 0) {
      EXPECT_GT(on.t_s, hit.t_arrival_s - 0.5e-3) << "seed " << seed;
      EXPECT_LT(on.t_s, hit.t_arrival_s + 3e-3) << "seed " << seed;
    }
    if (on.confidence > 0 && broadband.confidence <= 0) {
      EXPECT_LE(on.confidence, 0.2) << "heard in one octave only: little confidence";
    }
    EXPECT_EQ(OnsetDetector().Detect(quiet, kRate, 0.0, 0.2, 0.45).confidence, 0.0)
        << "seed " << seed;
  }
  RecordProperty("heard_broadband", heard_broadband);
  RecordProperty("heard_banded", heard_banded);
  EXPECT_GT(heard_banded, heard_broadband);
}

// Every field of OnsetOptions is checked: a NaN anywhere is a usage error naming the detector.
TEST(Onset, EveryOptionIsChecked) {
  EXPECT_NO_THROW(OnsetOptions().Check());
  const double nan = std::nan("");
  std::vector<std::function<void(OnsetOptions&)>> breakers = {
      [&](OnsetOptions& o) { o.highpass_hz = nan; },
      [&](OnsetOptions& o) { o.hop_ms = nan; },
      [&](OnsetOptions& o) { o.background_ms = nan; },
      [&](OnsetOptions& o) { o.min_jump_db = nan; },
      [&](OnsetOptions& o) { o.strong_share = 1.5; },
      [&](OnsetOptions& o) { o.ring_min_db = 3; },
      [&](OnsetOptions& o) { o.whiten_order = -1; },
      [&](OnsetOptions& o) { o.whiten_fit_ms = nan; },
      [&](OnsetOptions& o) { o.band_z = nan; },
      [&](OnsetOptions& o) { o.band_window_ms = 0; },
      [&](OnsetOptions& o) { o.aic_highpass_hz = nan; },
      [&](OnsetOptions& o) { o.pre_echo_db = nan; },
      [&](OnsetOptions& o) { o.ring_ms = nan; },
      [&](OnsetOptions& o) { o.detect_window_ms = nan; }};
  for (size_t k = 0; k < breakers.size(); ++k) {
    OnsetOptions o;
    breakers[k](o);
    try {
      o.Check();
      ADD_FAILURE() << "breaker " << k << " accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kUsage) << k;
      EXPECT_NE(std::string(e.what()).find("pipeline.onset"), std::string::npos) << e.what();
    }
  }
}

TEST(Onset, BounceUnderTheRingOfAMetalHit) {
  // A metal object rings for hundreds of ms; its bounce 0.3 s later at 0.15 of the speed is
  // below what the plain detection hears over the ring. The default detector's second try on
  // the whitened signal (the ring predicted away) hears it; with that try off nothing is heard.
  std::vector<float> x = Noise(kRate, 2e-4, 9);
  synth::AddImpact(Impact("metal", 0.1, 5.0), kRate, 0.0, &x);
  synth::ImpactParams bounce = Impact("metal", 0.4 + 0.3 / kRate, 5.0);
  bounce.impact_speed_m_s = 0.45;
  bounce.seed = 2;
  synth::AddImpact(bounce, kRate, 0.0, &x);
  const Onset on = OnsetDetector().Detect(x, kRate, 0.0, 0.35, 0.6);
  ASSERT_GT(on.confidence, 0.0);
  EXPECT_NEAR(on.t_s, bounce.t_arrival_s, 3.0 / kRate);
  OnsetOptions plain;
  plain.whiten_fallback_order = 0;
  plain.band_z = 0;
  EXPECT_EQ(OnsetDetector(plain).Detect(x, kRate, 0.0, 0.35, 0.6).confidence, 0.0)
      << "the plain detection hears it";
  OnsetOptions always;
  always.whiten_order = 16;
  EXPECT_NEAR(OnsetDetector(always).Detect(x, kRate, 0.0, 0.35, 0.6).t_s, bounce.t_arrival_s,
              3.0 / kRate);
}

TEST(Onset, PredictionErrorFilterRecoversAnAr2Process) {
  // x[n] = 1.6 x[n-1] - 0.8 x[n-2] + e[n]: the filter is [1, -1.6, 0.8].
  synth::Rng g(1);
  std::vector<double> x(20000, 0.0);
  for (size_t n = 2; n < x.size(); ++n) x[n] = 1.6 * x[n - 1] - 0.8 * x[n - 2] + g.Normal();
  const std::vector<double> a = PredictionErrorFilter(x.data(), x.size(), 2);
  ASSERT_EQ(a.size(), 3u);
  EXPECT_NEAR(a[1], -1.6, 0.03);
  EXPECT_NEAR(a[2], 0.8, 0.03);
  EXPECT_EQ(PredictionErrorFilter(x.data(), 5, 8).size(), 1u);  // too short: identity
}

}  // namespace
}  // namespace avd::pipeline
