// Sequences (pipeline/sequence.cc): subsampling keeps the PTS; frame interval and step on iPhone
// ticks.
#include "libavd/pipeline/sequence.h"

#include <gtest/gtest.h>

#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "support/test_support.h"

namespace avd::pipeline {
namespace {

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

// LoadClip: every frame at the analysis size in its own pixels (the arena's slots do not share),
// each with the container's PTS, and the soundtrack (read beside the frames) with its
// first-sample time, as the readers give them one by one.
TEST(Sequence, LoadClipKeepsEveryFrameWithItsPtsAndTheSoundtrack) {
  const std::string path = test::DataPath("with-gps.mov").string();
  ClipLoadOptions o;
  o.max_size_px = 284;
  const Sequence s = LoadClip(path, o);
  EXPECT_EQ(s.source_size, cv::Size(568, 320));
  media::VideoReaderOptions vo;
  vo.scale_in_yuv = true;
  vo.width = 284;
  vo.height = 160;
  media::VideoReader r(path, vo);
  media::VideoFrame f;
  size_t n = 0;
  while (r.Read(&f)) {
    ASSERT_LT(n, s.frames.size());
    ASSERT_EQ(s.frames[n].size(), cv::Size(284, 160));
    ASSERT_TRUE(s.frames[n].isContinuous());
    EXPECT_EQ(s.pts_s[n], f.pts_s);
    EXPECT_EQ(cv::norm(s.frames[n], f.image, cv::NORM_INF), 0.0) << "frame " << n;
    ++n;
  }
  ASSERT_EQ(n, s.frames.size());
  ASSERT_EQ(n, 120u);
  // 120 frames span four 32-frame slabs: no two frames share pixels.
  for (size_t i = 1; i < n; ++i) ASSERT_NE(s.frames[i].data, s.frames[i - 1].data);
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = o.audio_rate_hz;  // 48 kHz from the clip's 44.1
  const media::AudioBuffer a = media::ReadAudio(path, ao);
  EXPECT_EQ(s.audio, a.samples);
  EXPECT_EQ(s.audio_t0_s, a.t0_s);
  EXPECT_EQ(s.audio_rate, a.sample_rate_hz);
  EXPECT_TRUE(s.damage.clean());
}

}  // namespace
}  // namespace avd::pipeline
