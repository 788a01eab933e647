// The ms level (pipeline/contact.cc): a box track whose one shaking edge is outweighed by the
// steady ones.
#include "libavd/pipeline/contact.h"

#include <gtest/gtest.h>

#include <cmath>

namespace avd::pipeline {
namespace {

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

}  // namespace
}  // namespace avd::pipeline
