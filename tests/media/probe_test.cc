// Probe facts against ffprobe, frame by frame (acceptance 3 of the foundation).
#include "libavd/media/probe.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "libavd/core/json.h"
#include "libavd/media/clip_writer.h"
#include "support/test_support.h"

namespace avd::media {
namespace {

using nlohmann::json;
using test::Quote;

// ffprobe's view of every video frame: pts (ticks), pts_time and key_frame.
json FfprobeFrames(const std::string& path) {
  const auto r = test::RunCommand(
      "ffprobe -v error -select_streams v:0 -show_entries "
      "frame=pts,pts_time,best_effort_timestamp,key_frame -of json " +
      Quote(path));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return json::parse(r.out)["frames"];
}

void ExpectSameFramesAsFfprobe(const std::string& path) {
  const json ff = FfprobeFrames(path);
  ProbeOptions o;
  o.frames = true;
  const ProbeResult p = Probe(path, o);
  ASSERT_TRUE(p.video);
  ASSERT_EQ(p.video->timestamps.size(), ff.size());
  for (size_t i = 0; i < ff.size(); ++i) {
    const json& f = ff[i];
    if (!f.contains("best_effort_timestamp")) {
      // ffprobe shows no time at all (N/A): ours must say it extrapolated.
      EXPECT_TRUE(p.video->timestamps[i].pts_estimated) << "frame " << i;
      ASSERT_GT(i, 0u) << "the first frame has no time to extrapolate from";
      EXPECT_GT(p.video->timestamps[i].pts, p.video->timestamps[i - 1].pts);
      continue;
    }
    EXPECT_FALSE(p.video->timestamps[i].pts_estimated) << "frame " << i;
    const int64_t ticks =
        f.contains("pts") ? f["pts"].get<int64_t>() : f["best_effort_timestamp"].get<int64_t>();
    EXPECT_EQ(p.video->timestamps[i].pts, ticks) << "frame " << i;
    const double ff_s = f.contains("pts_time") ? std::stod(f["pts_time"].get<std::string>())
                                               : p.video->time_base.seconds(ticks);
    EXPECT_NEAR(p.video->timestamps[i].pts_s, ff_s, 0.5e-6) << "frame " << i;
    EXPECT_EQ(p.video->timestamps[i].key, f["key_frame"].get<int>() == 1) << "frame " << i;
  }
}

TEST(Probe, RealIphoneClipFacts) {
  const std::string path = test::DataPath("with-gps.mov").string();
  ProbeOptions o;
  o.frames = true;
  const ProbeResult p = Probe(path, o);
  EXPECT_EQ(p.make, "Apple");
  EXPECT_EQ(p.model, "iPhone 6");
  EXPECT_EQ(p.software, "12.3");
  ASSERT_TRUE(p.video);
  EXPECT_EQ(p.video->codec, "h264");
  EXPECT_EQ(p.video->width, 568);
  EXPECT_EQ(p.video->height, 320);
  EXPECT_EQ(p.video->frames, 120);
  EXPECT_EQ(p.video->time_base.str(), "1/600");
  EXPECT_TRUE(p.video->vfr);  // one frame lasts 21 ticks, the others 20
  EXPECT_EQ(p.video->rotation_deg, -90);
  EXPECT_NEAR(p.video->frame_duration_min_s, 20.0 / 600, 1e-12);
  EXPECT_NEAR(p.video->frame_duration_max_s, 21.0 / 600, 1e-12);
  ASSERT_TRUE(p.audio);
  EXPECT_EQ(p.audio->codec, "aac");
  EXPECT_EQ(p.audio->sample_rate_hz, 44100);
  EXPECT_EQ(p.audio->channels, 1);
  EXPECT_EQ(p.audio->start_s, 0.0);
  ASSERT_TRUE(p.av_offset_s());
  EXPECT_EQ(*p.av_offset_s(), 0.0);
  bool slow_motion_warning = false;
  for (const auto& w : p.warnings)
    slow_motion_warning |= w.find("not slow motion") != std::string::npos;
  EXPECT_TRUE(slow_motion_warning);
  ExpectSameFramesAsFfprobe(path);
  // The JSON form holds to its schema.
  EXPECT_TRUE(avd::json::Check(ProbeToJson(p, true), avd::json::Schema("probe")).empty());
}

TEST(Probe, GeneratedClipsWithBFramesAndAacMatchFfprobe) {
  test::TempDir dir;
  for (int b : {0, 3}) {
    ClipWriterOptions o;
    o.width = 96;
    o.height = 64;
    o.max_b_frames = b;
    o.gop_size = 30;
    o.audio_codec = AudioCodec::kAac;
    o.metadata = {{"com.apple.quicktime.make", "Apple"},
                  {"com.apple.quicktime.model", "iPhone XR"}};
    const auto path = dir / ("b" + std::to_string(b) + ".mov");
    ClipWriter w(path, o);
    for (int i = 0; i < 100; ++i)
      w.WriteVideoFrameTicks(test::PatternFrame(96, 64, i, -1), (5 * i + 1) / 2);
    w.WriteAudio(std::vector<float>(48000 / 2, 0.0f));
    w.Finish();
    ExpectSameFramesAsFfprobe(path.string());
    const ProbeResult p = Probe(path.string());
    EXPECT_EQ(p.model, "iPhone XR");
    EXPECT_TRUE(p.video->vfr);
    EXPECT_NEAR(p.video->fps_measured, 240.0, 0.5);
    EXPECT_EQ(p.audio->skip_start_samples, 1024);
    EXPECT_EQ(p.audio->samples, 24000);
    EXPECT_EQ(p.audio->start_s, 0.0);
  }
}

}  // namespace
}  // namespace avd::media

namespace avd::media {
namespace {

// AVI has no per-packet PTS: the timestamps are FFmpeg's best effort, the same ffprobe shows.
TEST(Probe, AviWithoutPtsGetsBestEffortTimestamps) {
  test::TempDir dir;
  const auto path = (dir / "old.avi").string();
  const auto made = test::RunCommand(
      "ffmpeg -v error -y -f lavfi -i testsrc=rate=240:size=96x64 -frames:v 48 "
      "-c:v mpeg4 -bf 2 " +
      test::Quote(path));
  ASSERT_EQ(made.exit_code, 0) << made.err;
  ExpectSameFramesAsFfprobe(path);
  const ProbeResult p = Probe(path);
  EXPECT_EQ(p.video->frames, 48);
  EXPECT_EQ(p.video->estimated_pts_frames, 1) << "the last B-frame has no time in the AVI";
  EXPECT_NEAR(p.video->fps_measured, 240.0, 1e-6);
}

}  // namespace
}  // namespace avd::media
