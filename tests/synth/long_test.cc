// Long recordings (issue 17, SynthOptions::events_per_minute): one fixed camera, a throw a slot
// at the anchors in turn, each throw its own object, the drift on the audio clock.
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "libavd/core/error.h"
#include "libavd/synth/audio.h"
#include "libavd/synth/render.h"
#include "libavd/synth/session.h"
#include "synth/synth_support.h"

namespace avd::synth {
namespace {
using test_helpers::Small;

SynthOptions LongOptions() { return test_helpers::SmallLongRecording("unused", 3); }

TEST(SynthLong, ThrowsFollowOneAnotherAtEveryAnchorInView) {
  const SynthOptions o = LongOptions();
  const SessionPlan plan = PlanSession(o);
  ASSERT_EQ(plan.clips.size(), 1u);
  ASSERT_EQ(plan.anchors.size(), 4u);
  const ClipPlan& c = plan.clips[0];
  ASSERT_EQ(c.takes.size(), 5u);  // floor((12 - 0.5) / 2)
  EXPECT_EQ(c.frame_ticks.size(), 12u * 240u);
  std::set<int> anchors;
  for (size_t k = 0; k < c.takes.size(); ++k) {
    const Take& t = c.takes[k];
    anchors.insert(t.anchor);
    EXPECT_GE(t.trajectory.release_s(), 2.0 * static_cast<double>(k)) << "take " << k;
    EXPECT_NEAR(t.t_end_s, 2.0 * static_cast<double>(k + 1) - 0.1, 1e-9);
    if (k > 0) {
      EXPECT_GT(t.trajectory.release_s(), c.takes[k - 1].t_end_s + 0.1);
    }
    ASSERT_FALSE(t.trajectory.contacts().empty());
    // Its first contact lands on its anchor, which the fixed camera sees.
    const Anchor& a = plan.anchors[static_cast<size_t>(t.anchor)];
    EXPECT_LT((t.trajectory.contacts().front().point_m - a.contact_point_m).norm(), 1e-9);
    Eigen::Vector2d uv;
    ASSERT_TRUE(c.camera.Project(a.contact_point_m, &uv));
    EXPECT_GT(uv.x(), 0);
    EXPECT_LT(uv.x(), o.width);
    EXPECT_GT(uv.y(), 0);
    EXPECT_LT(uv.y(), o.height);
  }
  EXPECT_GE(anchors.size(), 3u) << "the throws go round the anchors";
  ASSERT_GE(c.events.size(), c.takes.size());
  for (const EventTruth& e : c.events) {
    ASSERT_GE(e.take, 0);
    const Take& t = c.takes[static_cast<size_t>(e.take)];
    EXPECT_LT(e.t_contact_s, t.t_end_s);
    EXPECT_GE(e.t_contact_s, t.trajectory.release_s());
    EXPECT_EQ(&c.MaterialOf(e), t.material);
    // The frame bracket in the recording's PTS, and the drift on the audio clock.
    EXPECT_LE(c.FramePts(static_cast<size_t>(e.frame_e)), e.t_contact_s);
    EXPECT_GT(c.FramePts(static_cast<size_t>(e.frame_s)), e.t_contact_s);
    EXPECT_DOUBLE_EQ(e.t_sound_s, e.t_sound_undrifted_s * (1 + 30e-6));
  }
}

TEST(SynthLong, EachFrameShowsTheThrowOfItsSlotOnly) {
  const SynthOptions o = LongOptions();
  const SessionPlan plan = PlanSession(o);
  const ClipPlan& c = plan.clips[0];
  const FrameRenderer r(c, plan.anchors, plan.rig, /*sensor_noise=*/false);
  for (const Take& t : c.takes) {
    const Contact& k = t.trajectory.contacts().front();
    EXPECT_FALSE(r.RenderObjectAt(k.t_s).coverage.empty()) << "seen as it lands";
    EXPECT_TRUE(r.RenderObjectAt(t.t_end_s + 0.02).coverage.empty()) << "taken away";
    EXPECT_TRUE(r.RenderObjectAt(t.trajectory.release_s() - 0.02).coverage.empty())
        << "not there before it is let go";
  }
}

void ExpectBlocksAreTheWholeTrack(const SessionPlan& plan) {
  ClipPlan whole_clip = plan.clips[0], block_clip = plan.clips[0];
  ClipAudioOptions ao;
  ao.band_hz = 300;
  ao.impacts = plan.impacts.get();
  const std::vector<float> whole = RenderClipAudio(&whole_clip, ao);
  std::vector<float> joined;
  int blocks = 0;
  RenderClipAudioBlocks(&block_clip, ao, 1.7, [&](const std::vector<float>& b) {
    joined.insert(joined.end(), b.begin(), b.end());
    ++blocks;
  });
  EXPECT_EQ(blocks, 8);  // 12 s in 1.7 s blocks
  ASSERT_EQ(joined.size(), whole.size());
  double worst = 0;
  for (size_t i = 0; i < whole.size(); ++i)
    worst = std::max(worst, static_cast<double>(std::abs(joined[i] - whole[i])));
  EXPECT_LT(worst, 1e-5);
  ASSERT_FALSE(plan.clips[0].sounds.empty());
  for (size_t k = 0; k < whole_clip.events.size(); ++k) {
    const EventTruth& a = whole_clip.events[k];
    const EventTruth& b = block_clip.events[k];
    EXPECT_EQ(a.sound_seed, b.sound_seed);
    EXPECT_DOUBLE_EQ(a.peak_level, b.peak_level);
    ASSERT_TRUE(std::isfinite(b.band_snr_db)) << k;
    EXPECT_NEAR(a.band_snr_db, b.band_snr_db, 0.01) << k;
  }
}

// The long recording's soundtrack in blocks (never whole in memory) is the whole track: the
// same noise sequence, each sound rendered whole and mixed across block edges, the band SNR of
// each event measured alike.
TEST(SynthLong, TheSoundtrackInBlocksIsTheWholeTrack) {
  for (const bool recorded : {false, true}) {
    SynthOptions o = LongOptions();
    o.sound_distractor_prob = 1.0;  // claps and knocks too
    // A recording's lead-in and tail reach across the blocks' edges too.
    if (recorded) o.impacts_dir = AVD_SOURCE_DIR "/data/impacts";
    ExpectBlocksAreTheWholeTrack(PlanSession(o));
  }
  // A reverberant room: its tail runs on across every block's edge.
  SynthOptions o = LongOptions();
  o.reverb_prob = 1.0;
  const SessionPlan plan = PlanSession(o);
  ASSERT_TRUE(plan.clips[0].reverb);
  ExpectBlocksAreTheWholeTrack(plan);
}

TEST(SynthLong, ShortClipsKeepTheirOwnThrowAndNoTakes) {
  const SessionPlan plan = PlanSession(Small("unused", 2, 7));
  for (const ClipPlan& c : plan.clips) {
    EXPECT_TRUE(c.takes.empty());
    for (const EventTruth& e : c.events) EXPECT_EQ(e.take, -1);
  }
  SynthOptions bad = Small("unused", 1, 7);
  bad.duration_s = 120;
  EXPECT_THROW(PlanSession(bad), Error) << "over 60 s needs events_per_minute";
}

}  // namespace
}  // namespace avd::synth
