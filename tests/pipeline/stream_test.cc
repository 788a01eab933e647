// A long recording as a stream (issue 17, pipeline/stream.h): windows around candidate sounds
// hold every sound's possible sight and answer for each sound once; events come out on the
// recording's clocks and frame indices.
#include "libavd/pipeline/stream.h"

#include <gtest/gtest.h>

#include <cmath>

#include "libavd/core/json.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"

namespace avd::pipeline {
namespace {

TEST(Stream, WindowsHoldEverySightAndAnswerForEachSoundOnce) {
  const PipelineOptions po;
  Calibration cal;
  Sequence like;
  like.temperature_c = 20;
  const StreamOptions so;
  // A bounce run (0.25 s apart), a lone sound, then a long run of sounds every 0.4 s.
  std::vector<AudioCandidate> c;
  for (double t : {5.0, 5.25, 5.5, 20.0}) c.push_back({t, 20});
  for (int k = 0; k < 20; ++k) c.push_back({40.0 + 0.4 * k, 20});
  const double lag = po.max_range_m * (1 / SpeedOfSound(20) - 1 / kSpeedOfLight_m_s);
  for (const bool calibrated : {false, true}) {
    cal.calibrated = calibrated;
    cal.t_hw_s = 0.04;
    cal.drift_ppm = 30;
    const std::vector<StreamWindow> w = PlanStreamWindows(c, po, cal, like, so);
    ASSERT_GE(w.size(), 4u);
    EXPECT_EQ(w[0].candidates, 3) << "the bounces share a window";
    for (size_t i = 0; i < w.size(); ++i) {
      EXPECT_LE(w[i].video_to_s - w[i].video_from_s, so.max_window_s + 1e-9);
      if (i > 0) {
        EXPECT_EQ(w[i].owns_from_s, w[i - 1].owns_to_s) << "no gap, no overlap";
      }
    }
    for (const AudioCandidate& a : c) {
      int owners = 0;
      for (const StreamWindow& x : w) {
        if (a.t_s < x.owns_from_s || a.t_s >= x.owns_to_s) continue;
        ++owners;
        // Its window holds every instant its sight can lie at, with the fall before it.
        const double off_hi = calibrated ? cal.OffsetAt("", "", a.t_s) + so.calibrated_margin_s
                                         : po.uncalibrated_t_hw_max_s;
        const double off_lo = calibrated ? cal.OffsetAt("", "", a.t_s) - so.calibrated_margin_s
                                         : po.uncalibrated_t_hw_min_s;
        EXPECT_LE(x.video_from_s, a.t_s - off_hi - lag - so.before_s + 1e-9);
        EXPECT_GE(x.video_to_s, a.t_s - off_lo + so.after_s - 1e-9);
      }
      EXPECT_EQ(owners, 1) << a.t_s;
    }
  }
}

// A 12 s recording of six throws (2 s slots) through RunStream: the events it finds are the
// throws' contacts at their own frames of the recording (not of a window), and their ranges
// hold with the drift in the calibration.
TEST(Stream, EventsComeOutOnTheRecordingsClocksAndFrames) {
  test::TempDir dir;
  synth::SynthOptions o;
  o.out_dir = dir.path() / "s";
  o.clips = 1;
  o.seed = 5;
  o.width = 480;
  o.height = 270;
  o.duration_s = 12.5;
  o.events_per_minute = 30;
  o.range_min_m = 6;
  o.range_max_m = 12;
  o.focal_px = 1500;
  o.audio_drift_ppm = 800;  // 10 ms over the recording: 3 m if left out
  o.visual_distractor_prob = 0;
  o.sound_distractor_prob = 0;
  o.preset = "ultrafast";
  o.lidar_scan_s = 0.3;
  o.zed = false;
  o.progress = false;
  synth::GenerateSession(o);
  const nlohmann::json truth = avd::json::ParseFile(o.out_dir / "truth.json");
  const nlohmann::json& clip = truth["clips"][0];
  Calibration cal;
  cal.calibrated = true;
  cal.t_hw_s = clip["t_hw_s"].get<double>();
  cal.drift_ppm = 800;
  Sequence like;
  like.temperature_c = clip["temperature_c"].get<double>();
  PipelineOptions po;
  po.visual.max_size_px = 240;
  const StreamResult r =
      RunStream((o.out_dir / "clips" / "clip_000.mov").string(), Pipeline(po), cal, like);
  EXPECT_EQ(r.frames, 3000);
  EXPECT_LT(r.frames_decoded, r.frames) << "windows, not the whole recording";
  int matched = 0;
  for (const Event& e : r.result.events) {
    for (const nlohmann::json& t : clip["events"]) {
      if (std::abs(e.t_video_s - t["t_contact_s"].get<double>()) > 0.003) continue;
      ++matched;
      EXPECT_EQ(e.frame_e, t["frame_e"].get<int>()) << e.t_video_s;
      EXPECT_NEAR(e.range_m, t["range_m"].get<double>(), 1.0) << e.t_video_s;
      // The drift term of its offset, from the calibration's t_ref (0): what the report takes
      // away to show the ranges without it.
      EXPECT_NEAR(e.drift_s, 800e-6 * e.t_video_s, 1e-9);
      EXPECT_NEAR(e.t_hw_s, cal.OffsetAt("", "", e.t_video_s), 1e-9);
    }
  }
  EXPECT_GE(matched, 3) << r.result.events.size() << " events";
}

}  // namespace
}  // namespace avd::pipeline
