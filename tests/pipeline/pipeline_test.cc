// The whole pipeline (pipeline/pipeline.cc) on synthetic clips whose contacts fall between frames
// (libavd/synth renders them from exact trajectories): contact and depth, a bounce whose sound a
// knock took, a quiet clip, options.
#include "libavd/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <cmath>

#include "libavd/core/error.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/render.h"
#include "libavd/synth/session.h"
#include "pipeline/pipeline_support.h"

namespace avd::pipeline {
namespace {
using test_helpers::Impact;
using test_helpers::kRate;
using test_helpers::Noise;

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
