// The pipeline's segmentation of a recording's object (pipeline/segment.cc): the masks a build
// stores for real recordings, checked against the renderer's exact coverage.
#include "libavd/pipeline/segment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "pipeline/pipeline_support.h"

namespace avd::pipeline {
namespace {
using test_helpers::Render;
using test_helpers::RenderedClip;

// The renderer's object mask of frame i (coverage >= 0.5), 0/1 over the whole frame.
cv::Mat TruthMask(const RenderedClip& r, size_t i) {
  cv::Mat m = cv::Mat::zeros(r.seq.frames[i].size(), CV_8U);
  if (r.coverage[i].empty()) return m;
  const cv::Rect in = r.roi[i] & cv::Rect(cv::Point(), m.size());
  cv::Mat part = r.coverage[i](in - r.roi[i].tl()) >= 0.5f;
  part.copyTo(m(in), part);
  return m / 255;
}

TEST(Segment, MasksFollowTheObjectFromItsFallToWhereItRests) {
  const RenderedClip clip = Render(3, "wood");
  ASSERT_FALSE(clip.plan.events.empty());
  const Segmentation s = SegmentObject(clip.seq, Calibration{});
  ASSERT_EQ(s.masks.size(), clip.seq.frames.size());
  ASSERT_FALSE(s.events.empty());
  for (const Event& e : s.events) {
    double nearest = 1;
    for (const auto& t : clip.plan.events)
      nearest = std::min(nearest, std::abs(e.t_video_s - t.t_contact_s));
    EXPECT_LT(nearest, 0.5e-3) << "event at " << e.t_video_s;
  }
  // Frame by frame against the exact coverage: where the object is seen, its mask overlaps.
  int seen = 0, masked = 0;
  std::vector<double> ious;
  for (size_t i = 0; i < clip.seq.frames.size(); ++i) {
    const cv::Mat t = TruthMask(clip, i);
    const bool in_view = cv::countNonZero(t) >= 20;
    const bool has = !s.masks[i].empty() && cv::countNonZero(s.masks[i]) > 0;
    seen += in_view;
    masked += in_view && has;
    if (!has) continue;
    EXPECT_TRUE(in_view) << "a mask where the object is not (frame " << i << ")";
    if (in_view) ious.push_back(MaskIoU(s.masks[i] * 255, t * 255));
  }
  ASSERT_GT(seen, 50);
  // Most of the frames that show it: from when it is well in view to the end (it lies still
  // after its last bounce and is kept where it lies).
  EXPECT_GE(masked, 0.9 * seen) << masked << " of " << seen;
  ASSERT_FALSE(ious.empty());
  std::sort(ious.begin(), ious.end());
  EXPECT_GE(ious[ious.size() / 2], 0.9);
  EXPECT_GE(ious[ious.size() / 10], 0.8);
  const size_t last = clip.seq.frames.size() - 1;
  EXPECT_FALSE(s.masks[last].empty()) << "the object at rest in the last frame";
}

TEST(Segment, ASoundThatContradictsTheKnownRangeIsNotTheEvents) {
  const RenderedClip clip = Render(3, "wood");
  const double range_m = clip.plan.events.front().range_m;
  EXPECT_FALSE(SegmentObject(clip.seq, Calibration{}, {}, range_m).events.empty());
  // 100 m further away, its sound would arrive 0.29 s later than it did: before the light,
  // less any device offset the uncalibrated pipeline allows.
  const Segmentation far = SegmentObject(clip.seq, Calibration{}, {}, range_m + 100);
  EXPECT_TRUE(far.events.empty());
  EXPECT_GT(far.dropped_events, 0);
}

}  // namespace
}  // namespace avd::pipeline
