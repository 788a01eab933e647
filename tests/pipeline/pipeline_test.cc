// The pipeline's stages on inputs with known answers: a synthetic clip whose contacts fall
// between frames (libavd/synth renders them from exact trajectories), impacts starting at a
// fractional sample, and the depth formula.
#include "libavd/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "libavd/core/error.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/pipeline/contact.h"
#include "libavd/pipeline/depth.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/render.h"
#include "libavd/synth/rng.h"
#include "libavd/synth/session.h"

namespace avd::pipeline {
namespace {

constexpr int kRate = 48000;
// The buried hits' peak over the noise RMS (at 1.5 some onsets land 1 ms early or 8 ms late).
constexpr double kWeakPeakRatio = 1.7;

// Gaussian noise from the suite's own generator: std::normal_distribution differs across
// standard libraries, and these tests compare numbers.
std::vector<float> Noise(size_t n, double rms, uint32_t seed) {
  synth::Rng g(seed);
  std::vector<float> x(n);
  for (float& v : x) v = static_cast<float>(g.Normal(0.0, rms));
  return x;
}

synth::ImpactParams Impact(const char* material, double t_arrival_s, double range_m) {
  synth::ImpactParams p;
  p.material = &synth::MaterialByName(material);
  p.t_arrival_s = t_arrival_s;
  p.range_m = range_m;
  p.impact_speed_m_s = 3.0;
  return p;
}

TEST(Depth, FormulaAndInverse) {
  // d = c·v·T/(c − v) with T = t_audio − t_video − t_hw.
  const double v = SpeedOfSound(20.0);
  const double t = 0.1;
  const double expect = kSpeedOfLight_m_s * v * t / (kSpeedOfLight_m_s - v);
  EXPECT_NEAR(RangeFromTimes(1.0, 1.0 + t + 0.03, 0.03, 20.0), expect, 1e-9);
  EXPECT_NEAR(expect, 34.321, 0.01);  // 1 ms = 0.34 m
  // OffsetFor inverts it.
  const double off = OffsetFor(1.0, 1.2, 25.0, 10.0);
  EXPECT_NEAR(RangeFromTimes(1.0, 1.2, off, 10.0), 25.0, 1e-9);
  EXPECT_LT(RangeFromTimes(1.0, 0.99, 0.0, 20.0), 0.0);  // sound before light: no range
}

TEST(Sequence, SubsampledKeepsThePts) {
  Sequence s;
  for (int i = 0; i < 10; ++i) {
    s.frames.emplace_back(4, 4, CV_8UC3, cv::Scalar::all(i));
    s.pts_s.push_back(0.01 + i * (i % 2 ? 0.0041 : 0.0042));
  }
  const Sequence q = s.Subsampled(4, 1);
  ASSERT_EQ(q.frames.size(), 3u);
  EXPECT_EQ(q.pts_s[0], s.pts_s[1]);
  EXPECT_EQ(q.pts_s[2], s.pts_s[9]);
  EXPECT_EQ(q.frames[1].at<cv::Vec3b>(0, 0)[0], 5);
}

TEST(Sequence, FrameIntervalAndStepOnIphoneTicks) {
  // 240 fps in a 1/600 s time base: steps alternate 2 and 3 ticks (3.33 and 5.00 ms). The mean
  // step is 1/240 s (a median would say 1/200 or 1/300), and the lower rates are every 2nd, 4th,
  // 8th frame.
  std::vector<double> pts;
  int tick = 0;
  for (int i = 0; i < 241; ++i) {
    pts.push_back(tick / 600.0);
    tick += i % 2 == 0 ? 2 : 3;
  }
  Sequence s;
  s.pts_s = pts;
  EXPECT_NEAR(s.FrameInterval(), 1.0 / 240, 1e-12);
  EXPECT_EQ(SubsampleStep(pts, 240), 1);
  EXPECT_EQ(SubsampleStep(pts, 120), 2);
  EXPECT_EQ(SubsampleStep(pts, 60), 4);
  EXPECT_EQ(SubsampleStep(pts, 30), 8);
  EXPECT_EQ(SubsampleStep(pts, 1000), 1) << "never below one frame";
  EXPECT_EQ(SubsampleStep({0.0}, 30), 1) << "one frame: nothing to step over";
}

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

// A synthetic clip rendered in memory (no codec): the truth is exact.
struct RenderedClip {
  synth::ClipPlan plan;
  Sequence seq;
};

RenderedClip Render(uint64_t seed, const char* material) {
  synth::SynthOptions o;
  o.out_dir = "unused";  // planned and rendered in memory only
  o.clips = 1;
  o.seed = seed;
  o.width = 480;
  o.height = 270;
  o.duration_s = 1.2;
  o.range_min_m = 4;
  o.range_max_m = 12;
  o.materials = {material};
  o.visual_distractor_prob = 0;
  o.sound_distractor_prob = 0;
  o.throw_prob = 0;
  o.progress = false;
  synth::SessionPlan plan = synth::PlanSession(o);
  RenderedClip r{plan.clips.at(0), {}};
  const synth::FrameRenderer renderer(r.plan, plan.anchors, plan.rig, /*sensor_noise=*/true);
  for (size_t i = 0; i < r.plan.frame_ticks.size(); ++i) {
    r.seq.frames.push_back(renderer.Render(i).bgr);
    r.seq.pts_s.push_back(r.plan.FramePts(i));
  }
  r.seq.audio = synth::RenderClipAudio(&r.plan, {});
  r.seq.audio_rate = kRate;
  r.seq.temperature_c = r.plan.temperature_c;
  r.seq.material = material;
  r.seq.id = r.plan.id;
  return r;
}

TEST(Pipeline, ContactBetweenFramesAndItsDepth) {
  // Every contact of a dropped wooden object lies between two frames; the frame level must
  // bracket it, the flow-level time land within half a millisecond, and the range follow.
  const RenderedClip clip = Render(3, "wood");
  ASSERT_FALSE(clip.plan.events.empty());
  Calibration cal;
  cal.calibrated = true;
  cal.t_hw_s = clip.plan.t_hw_s;
  const auto res = Pipeline().RunAll(clip.seq, cal, {Interp::kFlow, Interp::kNone});
  int checked = 0;
  for (const synth::EventTruth& t : clip.plan.events) {
    if (t.impact_speed_m_s < 1.0) continue;  // the last small hops
    const Event* got = nullptr;
    for (const Event& e : res.at(Interp::kFlow).events) {
      if (std::abs(e.t_video_s - t.t_contact_s) < 0.01) got = &e;
    }
    ASSERT_NE(got, nullptr) << "event " << t.index << " at " << t.t_contact_s << " s not found";
    EXPECT_EQ(got->frame_e, t.frame_e);
    EXPECT_EQ(got->frame_s, t.frame_s);
    EXPECT_GT(t.t_contact_s, clip.seq.pts_s[static_cast<size_t>(t.frame_e)]);
    EXPECT_LT(t.t_contact_s, clip.seq.pts_s[static_cast<size_t>(t.frame_s)]);
    EXPECT_NEAR(got->t_video_s, t.t_contact_s, 0.5e-3) << "event " << t.index;
    EXPECT_NEAR(got->t_audio_s, t.t_sound_s, 0.1e-3) << "event " << t.index;
    EXPECT_NEAR(got->range_m, t.range_m, 0.25) << "event " << t.index;
    ++checked;
  }
  EXPECT_GE(checked, 1);
  // Without interpolation the time is the middle of the bracket (frame level only).
  for (const Event& e : res.at(Interp::kNone).events) {
    const double mid = 0.5 * (clip.seq.pts_s[static_cast<size_t>(e.frame_e)] +
                              clip.seq.pts_s[static_cast<size_t>(e.frame_s)]);
    EXPECT_DOUBLE_EQ(e.t_video_s, mid);
  }
}

// A box track around a contact at t0 (between frames, 1/600 s ticks as an iPhone writes them):
// falling at 900 px/s, rebounding at 450 px/s, drifting right; edges rounded to whole pixels.
// `top_jitter_px` shakes the top edge alone (a mask bleeding into the backdrop).
FrameLevelResult BoxTrack(double t0, double top_jitter_px, Sequence* seq) {
  FrameLevelResult f;
  const int jitter[] = {2, -1, 1, -2, 2, 0, -2, 1, -1, 2};
  int tick = 0;
  for (int i = 0; i < 10; ++i) {
    const double t = tick / 600.0;
    tick += i % 2 == 0 ? 2 : 3;
    const double cy = 100 + (t < t0 ? 900 * (t - t0) : -450 * (t - t0));
    const double cx = 200 + 120 * t;
    const int top = static_cast<int>(std::lround(cy - 20 + top_jitter_px * jitter[i] / 2.0));
    const int bottom = static_cast<int>(std::lround(cy + 20));
    const int left = static_cast<int>(std::lround(cx - 20));
    f.track.frames.push_back(i);
    f.track.t_s.push_back(t);
    f.track.centroid.emplace_back(cx, cy);
    f.track.box.emplace_back(left, top, 40, bottom - top);
    seq->pts_s.push_back(t);
    if (t < t0) f.split = static_cast<size_t>(i);
  }
  f.ok = true;
  f.frame_e = static_cast<int>(f.split);
  f.frame_s = f.frame_e + 1;
  f.t_e_s = f.track.t_s[f.split];
  f.t_s_s = f.track.t_s[f.split + 1];
  return f;
}

TEST(MsLevel, ABoxEdgeThatShakesIsOutweighedByTheSteadyOnes) {
  const double t0 = 0.0191;  // between frames 4 (16.7 ms) and 5 (20.0 ms)
  Sequence seq;
  const FrameLevelResult f = BoxTrack(t0, 2.0, &seq);
  ASSERT_LT(f.t_e_s, t0);
  ASSERT_GT(f.t_s_s, t0);
  MsLevelOptions plain;
  plain.weigh_track_coordinates = false;
  const double box = ContactTimer().Time(seq, f, Interp::kBox).t_s;
  const double box_plain = ContactTimer(plain).Time(seq, f, Interp::kBox).t_s;
  const double center = ContactTimer().Time(seq, f, Interp::kCenter).t_s;
  EXPECT_NEAR(box, t0, 0.2e-3);
  // Unweighted, the shaking edge drags the box's answer as far as it drags the centre's (which
  // mixes it into its y before any weighting can tell it apart).
  EXPECT_GT(std::abs(box_plain - t0), 2 * std::abs(box - t0));
  EXPECT_GT(std::abs(center - t0), 2 * std::abs(box - t0));
  // Clean edges: every variant meets at the contact, weighted or not.
  Sequence clean_seq;
  const FrameLevelResult clean = BoxTrack(t0, 0.0, &clean_seq);
  for (const MsLevelOptions& o : {MsLevelOptions{}, plain}) {
    for (Interp i : {Interp::kBox, Interp::kCenter, Interp::kCentroid}) {
      EXPECT_NEAR(ContactTimer(o).Time(clean_seq, clean, i).t_s, t0, 0.2e-3) << InterpName(i);
    }
  }
}

TEST(Pipeline, ABounceWhoseSoundAKnockTookGetsItsOwnBack) {
  // A rubber object bouncing twice, 10.5 m away: both bounces' sounds say the same range. A
  // knock 3 m from the phone just after the first contact (earlier and louder than that
  // impact's sound, inside its window) is the first bounce's pick. The second bounce's range
  // explains the first one's sound heard again near its expected arrival, the knock's range
  // explains nothing, so the first bounce gets its sound back. With the consistency off the
  // knock stands.
  RenderedClip clip = Render(6, "rubber");
  std::vector<const synth::EventTruth*> bounces;
  for (const synth::EventTruth& t : clip.plan.events) {
    if (t.impact_speed_m_s >= 1.0) bounces.push_back(&t);
  }
  ASSERT_EQ(bounces.size(), 2u);
  const synth::EventTruth& first = *bounces[0];
  ASSERT_GT(first.range_m, 8.0) << "the knock must be far enough ahead of the sound to disagree";
  synth::ImpactParams knock = Impact("wood", first.t_contact_s + clip.plan.t_hw_s + 0.003, 3.0);
  knock.seed = 11;
  synth::AddImpact(knock, kRate, 0.0, &clip.seq.audio);
  Calibration cal;
  cal.calibrated = true;
  cal.t_hw_s = clip.plan.t_hw_s;
  auto first_event = [&](double tolerance) {
    PipelineOptions o;
    o.bounce_range_tolerance = tolerance;
    for (const Event& e : Pipeline(o).Run(clip.seq, cal).events) {
      if (std::abs(e.t_video_s - first.t_contact_s) < 0.005) return e;
    }
    ADD_FAILURE() << "no event at the first bounce";
    return Event{};
  };
  EXPECT_NEAR(first_event(0.0).t_audio_s, knock.t_arrival_s, 0.5e-3)
      << "without the consistency the knock is the sound";
  // Within the consistency's own tolerance of the truth (the knock's tail still under it moves
  // the sample-level refinement by about 2 ms, 0.5 m).
  const double tolerance = PipelineOptions{}.bounce_range_tolerance;
  EXPECT_NEAR(first_event(tolerance).range_m, first.range_m, tolerance * first.range_m + 1.0);
}

TEST(Pipeline, QuietClipGivesNoEvents) {
  Sequence s;
  for (int i = 0; i < 60; ++i) {
    cv::Mat f(120, 160, CV_8UC3);
    cv::randu(f, 90, 110);
    s.frames.push_back(f);
    s.pts_s.push_back(i / 240.0);
  }
  s.audio = Noise(kRate / 4, 0.01, 2);
  const PipelineResult r = Pipeline().Run(s, Calibration{});
  EXPECT_TRUE(r.events.empty());
}

TEST(Options, BadValuesAreUsageErrors) {
  PipelineOptions o;
  o.max_range_m = 0;
  EXPECT_THROW(Pipeline{o}, avd::Error);
  OnsetOptions oo;
  oo.hop_ms = 0;
  EXPECT_THROW(OnsetDetector{oo}, avd::Error);
  EXPECT_THROW(ParseInterp("spline"), avd::Error);
  EXPECT_EQ(ParseInterp("bbox"), Interp::kBox);
}

}  // namespace
}  // namespace avd::pipeline
