// The whole pipeline (pipeline/pipeline.cc) on synthetic clips whose contacts fall between frames
// (libavd/synth renders them from exact trajectories): contact and depth, a bounce whose sound a
// knock took, a knock from farther than the object can be, a quiet clip, options.
#include "libavd/pipeline/pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "libavd/core/error.h"
#include "libavd/pipeline/audio_onset.h"
#include "libavd/synth/audio.h"
#include "pipeline/pipeline_support.h"

namespace avd::pipeline {
namespace {
using test_helpers::Impact;
using test_helpers::kRate;
using test_helpers::Noise;
using test_helpers::Render;
using test_helpers::RenderedClip;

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

// Clip b's object laid over clip a (by its coverage, dx pixels across and `shift` frames
// later) and its audio mixed in, moved by the same time to the sample: b's contacts and sounds
// in a's clocks come back in *truth.
Sequence TwoObjects(const RenderedClip& a, const RenderedClip& b, int dx, int shift,
                    std::vector<synth::EventTruth>* truth) {
  Sequence s = a.seq;
  for (size_t i = 0; i < s.frames.size(); ++i) {
    const int64_t jj = static_cast<int64_t>(i) - shift;
    if (jj < 0 || jj >= static_cast<int64_t>(b.seq.frames.size())) continue;
    const size_t j = static_cast<size_t>(jj);
    if (b.coverage[j].empty()) continue;
    const cv::Rect to = (b.roi[j] + cv::Point(dx, 0)) & cv::Rect(cv::Point(), s.frames[i].size());
    const cv::Rect from = to - cv::Point(dx, 0);
    cv::Mat out = s.frames[i].clone();
    for (int y = 0; y < to.height; ++y) {
      for (int x = 0; x < to.width; ++x) {
        const float al = b.coverage[j].at<float>(from.y - b.roi[j].y + y, from.x - b.roi[j].x + x);
        const cv::Vec3b p = b.seq.frames[j].at<cv::Vec3b>(from.y + y, from.x + x);
        cv::Vec3b& q = out.at<cv::Vec3b>(to.y + y, to.x + x);
        for (int c = 0; c < 3; ++c) q[c] = cv::saturate_cast<uint8_t>(q[c] * (1 - al) + p[c] * al);
      }
    }
    s.frames[i] = out;
  }
  // The shift in time, by the PTS at b's first contact, to the whole sample.
  const int fe = b.plan.events.front().frame_e;
  const double shift_s =
      a.seq.pts_s[static_cast<size_t>(fe + shift)] - b.seq.pts_s[static_cast<size_t>(fe)];
  const int64_t n = std::llround(shift_s * kRate);
  for (size_t k = 0; k < b.seq.audio.size(); ++k) {
    const int64_t to = static_cast<int64_t>(k) + n;
    if (to >= 0 && to < static_cast<int64_t>(s.audio.size()))
      s.audio[static_cast<size_t>(to)] += b.seq.audio[k];
  }
  for (synth::EventTruth t : b.plan.events) {
    t.t_contact_s += shift_s;
    t.t_sound_s += static_cast<double>(n) / kRate;
    truth->push_back(t);
  }
  return s;
}

const Event* Near(const PipelineResult& r, double t_contact_s) {
  for (const Event& e : r.events) {
    if (std::abs(e.t_video_s - t_contact_s) < 0.01) return &e;
  }
  return nullptr;
}

TEST(Pipeline, TwoObjectsEachGetTheirOwnSound) {
  // Two objects in one clip (multi-collision sequences, paper §V): b lands beside a, 30 ms or
  // more after it, and is heard 30 ms or more after it. Each contact gets its own sound.
  const RenderedClip a = Render(3, "wood"), b = Render(8, "metal");
  ASSERT_FALSE(a.plan.events.empty());
  ASSERT_FALSE(b.plan.events.empty());
  // Across: b's object 12 px right of everything a's object covers.
  int a_right = 0, b_left = 1 << 20;
  for (size_t i = 0; i < a.roi.size(); ++i) {
    if (!a.coverage[i].empty()) a_right = std::max(a_right, a.roi[i].br().x);
    if (!b.coverage[i].empty()) b_left = std::min(b_left, b.roi[i].x);
  }
  const int dx = a_right + 12 - b_left;
  // In time: the least whole-frame shift that puts b's first contact and its sound 30 ms or
  // more after a's.
  const synth::EventTruth& a0 = a.plan.events.front();
  const synth::EventTruth& b0 = b.plan.events.front();
  // The time a shift moves b by, from the two clips' PTS at b's first contact frame (as
  // TwoObjects applies it).
  auto moved_s = [&](int shift) {
    return a.seq.pts_s[static_cast<size_t>(b0.frame_e + shift)] -
           b.seq.pts_s[static_cast<size_t>(b0.frame_e)];
  };
  int shift = -b0.frame_e + 30;  // b's contact at frame 30 or later
  while (b0.t_contact_s + moved_s(shift) < a0.t_contact_s + 0.03 ||
         b0.t_sound_s + moved_s(shift) < a0.t_sound_s + 0.03) {
    ++shift;
  }
  std::vector<synth::EventTruth> b_truth;
  Sequence two = TwoObjects(a, b, dx, shift, &b_truth);
  // Close together: contacts and sounds 30 to 45 ms apart (the audio moved to the whole sample).
  const double contacts_s = b_truth.front().t_contact_s - a0.t_contact_s;
  const double sounds_s = b_truth.front().t_sound_s - a0.t_sound_s;
  ASSERT_GE(contacts_s, 0.03);
  ASSERT_LT(contacts_s, 0.045);
  ASSERT_GE(sounds_s, 0.03 - 0.5 / kRate);
  ASSERT_LT(sounds_s, 0.045);
  Calibration cal;
  cal.calibrated = true;
  cal.t_hw_s = a.plan.t_hw_s;
  const PipelineResult r = Pipeline().Run(two, cal);
  int checked = 0;
  auto check = [&](const synth::EventTruth& t, double t_hw_s, const char* who) {
    if (t.impact_speed_m_s < 1.0 || t.t_contact_s > two.pts_s.back() - 0.1) return;
    const Event* e = Near(r, t.t_contact_s);
    ASSERT_NE(e, nullptr) << who << " event " << t.index << " at " << t.t_contact_s << " s";
    EXPECT_NEAR(e->t_video_s, t.t_contact_s, 0.5e-3) << who << " event " << t.index;
    // b's sound carries b's own device offset: against a's calibration, its time is what counts.
    // (Two clips' noise floors under each sound: the pick moves by up to ~20 samples.)
    EXPECT_NEAR(e->t_audio_s, t.t_sound_s, 0.5e-3) << who << " event " << t.index;
    if (t_hw_s == cal.t_hw_s) {
      EXPECT_NEAR(e->range_m, t.range_m, 0.3) << who << " event " << t.index;
    }
    ++checked;
  };
  for (const synth::EventTruth& t : a.plan.events) check(t, a.plan.t_hw_s, "a's");
  for (const synth::EventTruth& t : b_truth) check(t, b.plan.t_hw_s, "b's");
  EXPECT_GE(checked, 3);
  // The turns localised side by side (PipelineOptions::threads, as avd-eval clip runs): the same
  // events, times and notes, in the same order.
  PipelineOptions side_by_side;
  side_by_side.threads = 2;
  const PipelineResult r2 = Pipeline(side_by_side).Run(two, cal);
  ASSERT_EQ(r2.events.size(), r.events.size());
  for (size_t i = 0; i < r.events.size(); ++i) {
    EXPECT_EQ(r2.events[i].t_video_s, r.events[i].t_video_s) << "event " << i;
    EXPECT_EQ(r2.events[i].t_audio_s, r.events[i].t_audio_s) << "event " << i;
    EXPECT_EQ(r2.events[i].frame_e, r.events[i].frame_e) << "event " << i;
  }
  EXPECT_EQ(r2.notes, r.notes);
}

TEST(Pipeline, AnObjectAFewMetresAwayDoesNotHearAKnockFrom70m) {
  // A wooden object dropped 4-12 m away makes no sound (its own impacts are left out); a knock
  // arrives as if from 70 m after its first contact. Without a focal length the knock is the
  // object's sound at about 70 m; with the camera's focal length the object's apparent size
  // rules out anything past about 0.6 m / its size times its range, and no event is left.
  RenderedClip clip = Render(3, "wood");
  ASSERT_FALSE(clip.plan.events.empty());
  const synth::EventTruth& first = clip.plan.events.front();
  const double v = SpeedOfSound(clip.plan.temperature_c);
  clip.seq.audio = Noise(clip.seq.audio.size(), 0.002, 5);
  synth::ImpactParams knock = Impact("wood", first.t_contact_s + clip.plan.t_hw_s + 70.0 / v, 3.0);
  knock.seed = 11;
  synth::AddImpact(knock, kRate, 0.0, &clip.seq.audio);
  Calibration cal;
  cal.calibrated = true;
  cal.t_hw_s = clip.plan.t_hw_s;
  const PipelineResult blind = Pipeline().Run(clip.seq, cal);
  ASSERT_FALSE(blind.events.empty()) << "without the prior the knock is taken";
  EXPECT_NEAR(blind.events.front().range_m, 70.0, 1.0);
  clip.seq.focal_px = clip.plan.camera.fx;
  clip.seq.principal_px = cv::Point2d(clip.plan.camera.cx, clip.plan.camera.cy);
  const PipelineResult seeing = Pipeline().Run(clip.seq, cal);
  for (const Event& e : seeing.events) ADD_FAILURE() << "an event at " << e.range_m << " m";
  EXPECT_TRUE(std::any_of(seeing.notes.begin(), seeing.notes.end(), [](const std::string& n) {
    return n.find("range prior") != std::string::npos;
  }));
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
  o = PipelineOptions{};
  o.threads = -1;
  EXPECT_THROW(Pipeline{o}, avd::Error);
  OnsetOptions oo;
  oo.hop_ms = 0;
  EXPECT_THROW(OnsetDetector{oo}, avd::Error);
  EXPECT_THROW(ParseInterp("spline"), avd::Error);
  EXPECT_EQ(ParseInterp("bbox"), Interp::kBox);
}

}  // namespace
}  // namespace avd::pipeline
