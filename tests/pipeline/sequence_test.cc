// Sequences (pipeline/sequence.cc): subsampling keeps the PTS; frame interval and step on iPhone
// ticks.
#include "libavd/pipeline/sequence.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace avd::pipeline
