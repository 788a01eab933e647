// The ms level (pipeline/contact.cc): a box track whose one shaking edge is outweighed by the
// steady ones.
#include "libavd/pipeline/contact.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <opencv2/imgproc.hpp>
#include <utility>
#include <vector>

namespace avd::pipeline {
namespace {

// A frame-level result over a track sampled at `times`: `at(i, t)` gives sample i's centroid and
// box; I_e is the last sample before the contact t0.
FrameLevelResult TrackAround(const std::vector<double>& times, double t0,
                             const std::function<std::pair<cv::Point2d, cv::Rect>(int, double)>& at,
                             Sequence* seq) {
  FrameLevelResult f;
  for (int i = 0; i < static_cast<int>(times.size()); ++i) {
    const double t = times[static_cast<size_t>(i)];
    const auto [centroid, box] = at(i, t);
    f.track.frames.push_back(i);
    f.track.t_s.push_back(t);
    f.track.centroid.push_back(centroid);
    f.track.box.push_back(box);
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

// The same track and sequence played twice as fast (30 -> 60 fps).
void DoubleSpeed(FrameLevelResult* f, Sequence* seq) {
  for (double& t : f->track.t_s) t /= 2;
  for (double& t : seq->pts_s) t /= 2;
  f->t_e_s /= 2;
  f->t_s_s /= 2;
}

// A box track around a contact at t0 (between frames, 1/600 s ticks as an iPhone writes them):
// falling at 900 px/s, rebounding at 450 px/s, drifting right; edges rounded to whole pixels.
// `top_jitter_px` shakes the top edge alone (a mask bleeding into the backdrop).
FrameLevelResult BoxTrack(double t0, double top_jitter_px, Sequence* seq) {
  const int jitter[] = {2, -1, 1, -2, 2, 0, -2, 1, -1, 2};
  std::vector<double> times;
  for (int i = 0, tick = 0; i < 10; ++i, tick += i % 2 == 1 ? 2 : 3) times.push_back(tick / 600.0);
  return TrackAround(
      times, t0,
      [&](int i, double t) {
        const double cy = 100 + (t < t0 ? 900 * (t - t0) : -450 * (t - t0));
        const double cx = 200 + 120 * t;
        const int top = static_cast<int>(std::lround(cy - 20 + top_jitter_px * jitter[i] / 2.0));
        const int bottom = static_cast<int>(std::lround(cy + 20));
        const int left = static_cast<int>(std::lround(cx - 20));
        return std::make_pair(cv::Point2d(cx, cy), cv::Rect(left, top, 40, bottom - top));
      },
      seq);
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

// A bounce filmed at 30 fps: the centroid falls and rises on parabolas with the same pull (2000
// px/s^2 down), the contact between two frames. Lines through two frames a side miss the
// curvature by ms; with the shared curvature taken out they meet at the contact.
FrameLevelResult ParabolicBounce(double t0, Sequence* seq, bool rests = false) {
  std::vector<double> times;
  for (int i = 0; i < 8; ++i) times.push_back(i / 30.0);
  return TrackAround(
      times, t0,
      [&](int, double t) {
        const double u = t - t0;
        const double cy = u >= 0 && rests ? 300 : 300 + (u < 0 ? 600 * u : -300 * u) + 1000 * u * u;
        return std::make_pair(cv::Point2d(200 + 40 * t, cy),
                              cv::Rect(180, static_cast<int>(cy) - 20, 40, 40));
      },
      seq);
}

TEST(MsLevel, GravityAcrossTheContactAt30Fps) {
  MsLevelOptions off;
  off.gravity = false;
  for (const double phase : {0.15, 0.5, 0.85}) {
    const double t0 = (3 + phase) / 30.0;
    Sequence seq;
    const FrameLevelResult f = ParabolicBounce(t0, &seq);
    const MsLevelResult with = ContactTimer().Time(seq, f, Interp::kCentroid);
    const MsLevelResult without = ContactTimer(off).Time(seq, f, Interp::kCentroid);
    EXPECT_NEAR(with.t_s, t0, 0.05e-3) << "phase " << phase;
    EXPECT_NEAR(with.gravity_px_s2, 1000, 1.0);
    EXPECT_TRUE(with.gravity_after);
    if (phase != 0.5) {
      EXPECT_GT(std::abs(without.t_s - t0), 1e-3) << "phase " << phase;
    }
  }
  // An object that stops dead at the contact: the curvature before it only, and the lines meet
  // at the contact again (a bounce's shared curvature would bend the resting side).
  for (const double phase : {0.15, 0.85}) {
    const double t0 = (3 + phase) / 30.0;
    Sequence seq;
    const FrameLevelResult f = ParabolicBounce(t0, &seq, true);
    const MsLevelResult rest = ContactTimer().Time(seq, f, Interp::kCentroid);
    EXPECT_FALSE(rest.gravity_after);
    EXPECT_NEAR(rest.gravity_px_s2, 1000, 1.0);
    EXPECT_NEAR(rest.t_s, t0, 0.05e-3) << "phase " << phase;
    // Without: the chord before the contact reaches the resting height late (0.3 ms at phase
    // 0.15, growing with the phase).
    EXPECT_GT(ContactTimer(off).Time(seq, f, Interp::kCentroid).t_s - t0, 0.25e-3) << phase;
  }
  // At 60 fps and above it is off (measured: it did not help there).
  Sequence fast;
  FrameLevelResult g = ParabolicBounce(3.5 / 30.0, &fast);
  DoubleSpeed(&g, &fast);
  EXPECT_EQ(ContactTimer().Time(fast, g, Interp::kCentroid).gravity_px_s2, 0.0);
}

// The frames of a track: a disc of radius 20 px with a quartered texture that turns 50 degrees a
// frame (a spinning ball), drawn at each sample's centroid on a plain backdrop; I_e's mask with it.
void DrawSpinningDisc(FrameLevelResult* f, Sequence* seq) {
  for (size_t i = 0; i < f->track.centroid.size(); ++i) {
    cv::Mat frame(240, 400, CV_8UC3, cv::Scalar(90, 90, 90));
    const cv::Point2d c = f->track.centroid[i];
    const cv::Point centre(static_cast<int>(std::lround(c.x)), static_cast<int>(std::lround(c.y)));
    for (int q = 0; q < 4; ++q) {
      const double a0 = 50.0 * static_cast<double>(i) + 90.0 * q;
      cv::ellipse(frame, centre, cv::Size(20, 20), a0, 0, 90,
                  q % 2 ? cv::Scalar(230, 200, 40) : cv::Scalar(20, 40, 160), cv::FILLED);
    }
    seq->frames.push_back(frame);
    f->track.box[i] = cv::Rect(centre.x - 20, centre.y - 20, 41, 41);
  }
  f->mask_e = cv::Mat::zeros(240, 400, CV_8U);
  const cv::Rect& b = f->track.box[f->split];
  cv::circle(f->mask_e, cv::Point(b.x + 20, b.y + 20), 20, cv::Scalar(255), cv::FILLED);
  f->box_e = b;
}

// At 30 fps the flow interp takes the track's time (its pixels' lines through two frames 33 ms
// apart miss by ms on rendered clips); at 60 fps the flow decides.
TEST(MsLevel, TheFlowInterpTakesTheTracksTimeAt30FpsOnly) {
  const double t0 = 3.4 / 30.0;
  Sequence seq;
  FrameLevelResult f = ParabolicBounce(t0, &seq);
  for (cv::Point2d& c : f.track.centroid) c.y -= 150;  // inside the 240 px frame
  DrawSpinningDisc(&f, &seq);
  const MsLevelResult track = ContactTimer().Time(seq, f, Interp::kCentroid);
  const MsLevelResult flow = ContactTimer().Time(seq, f, Interp::kFlow);
  EXPECT_NEAR(track.t_s, t0, 0.05e-3);
  EXPECT_EQ(flow.t_s, track.t_s);
  EXPECT_EQ(flow.pixels, 0);
  // The rule off: the flow's own time, from the disc's pixels.
  MsLevelOptions off;
  off.track_min_interval_s = 1.0;
  EXPECT_GT(ContactTimer(off).Time(seq, f, Interp::kFlow).pixels, 100);
  // The same bounce at 60 fps: the flow's time.
  Sequence fast;
  FrameLevelResult g = ParabolicBounce(3.4 / 30.0, &fast);
  DoubleSpeed(&g, &fast);
  for (cv::Point2d& c : g.track.centroid) c.y -= 150;
  DrawSpinningDisc(&g, &fast);
  EXPECT_GT(ContactTimer().Time(fast, g, Interp::kFlow).pixels, 100);
}

// The frame level's bracket one frame off at 30 fps (the lowest sample on the wrong side of the
// contact): the track's lines meet outside it, and inside the neighbouring one, which is taken.
TEST(MsLevel, At30FpsTheTrackMovesABracketOneFrameOff) {
  for (const double phase : {0.2, 0.5, 0.8}) {
    const double t0 = (3 + phase) / 30.0;
    Sequence seq;
    FrameLevelResult right = ParabolicBounce(t0, &seq);
    right.track.mask.assign(right.track.frames.size(), cv::Mat(4, 4, CV_8U, cv::Scalar(255)));
    for (const int off : {-1, 1}) {
      FrameLevelResult wrong = right;
      SetBracket(&wrong, static_cast<size_t>(static_cast<int>(right.split) + off));
      const FrameLevelResult fixed = ContactTimer().Rebracket(seq, wrong);
      EXPECT_EQ(fixed.split, right.split) << "phase " << phase << " off " << off;
      EXPECT_EQ(fixed.frame_e, right.frame_e);
      EXPECT_EQ(fixed.t_s_s, right.t_s_s);
      EXPECT_NEAR(ContactTimer().Time(seq, fixed, Interp::kFlow).t_s, t0, 0.05e-3);
      // Frames closer than track_min_interval_s (60 fps and up by default): the bracket stands.
      MsLevelOptions fast;
      fast.track_min_interval_s = 1.0;
      EXPECT_EQ(ContactTimer(fast).Rebracket(seq, wrong).split, wrong.split);
    }
    EXPECT_EQ(ContactTimer().Rebracket(seq, right).split, right.split);
  }
  // An object that stops dead: a bracket one frame late has I_e at rest already, and its lines
  // can meet inside it (early phases); the whole track's flight then fits the right split far
  // better.
  int inside_late = 0;
  for (const double phase : {0.2, 0.5, 0.8}) {
    const double t0 = (3 + phase) / 30.0;
    Sequence seq;
    FrameLevelResult right = ParabolicBounce(t0, &seq, true);
    right.track.mask.assign(right.track.frames.size(), cv::Mat(4, 4, CV_8U, cv::Scalar(255)));
    FrameLevelResult late = right;
    SetBracket(&late, right.split + 1);
    const bool inside = !ContactTimer().Time(seq, late, Interp::kCentroid).clamped;
    const FrameLevelResult fixed = ContactTimer().Rebracket(seq, late);
    EXPECT_EQ(fixed.split, right.split) << "phase " << phase << (inside ? " inside" : " outside");
    inside_late += inside ? 1 : 0;
    EXPECT_NEAR(ContactTimer().Time(seq, fixed, Interp::kFlow).t_s, t0, 0.05e-3) << phase;
    EXPECT_EQ(ContactTimer().Rebracket(seq, right).split, right.split) << phase;
  }
  EXPECT_GE(inside_late, 1);  // the flight's fit, not only the lines' meeting, was put to work
}

}  // namespace
}  // namespace avd::pipeline
