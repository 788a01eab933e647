// The frame level (pipeline/frame_level.cc) on a drawn clip whose mask loses the object's bottom
// at the contact: a dark, textured object lands on ground of the colour of its dark squares.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "libavd/pipeline/contact.h"
#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/visual_events.h"

namespace avd::pipeline {
namespace {

constexpr int kSize = 160;
constexpr int kSuper = 4;              // drawn this much finer, then averaged: sub-pixel motion
constexpr double kGroundY = 100;       // the backdrop above, the ground below (px)
const cv::Scalar kGround(70, 60, 50);  // the object's dark squares' colour (RGB)
const cv::Scalar kDark(72, 62, 52);
const cv::Scalar kLight(200, 200, 200);

constexpr double kSink = 6;   // px of the object's bottom below the ground line at the contact
constexpr double kG = 6000;   // px/s²
constexpr double kVIn = 900;  // px/s at the contact
// The object's top edge at time t: falling under gravity onto the ground, its bottom kSink px into
// the ground's rows at t0, rebounding at a third of the speed.
double Top(double t, double t0, double height_px) {
  const double y_contact = kGroundY + kSink - height_px;
  const double u = t - t0;
  if (u < 0) return y_contact + kVIn * u + 0.5 * kG * u * u;
  return y_contact - (kVIn / 3) * u + 0.5 * kG * u * u;
}

cv::Mat Frame(double top_px, bool with_object) {
  cv::Mat big(kSize * kSuper, kSize * kSuper, CV_8UC3, kGround);
  // The backdrop: stripes (a marker board) above the ground line.
  for (int y = 0; y < static_cast<int>(kGroundY * kSuper); ++y) {
    for (int x = 0; x < big.cols; ++x) {
      const bool stripe = ((x + y) / (12 * kSuper)) % 2 == 0;
      big.at<cv::Vec3b>(y, x) = stripe ? cv::Vec3b(240, 120, 20) : cv::Vec3b(235, 235, 235);
    }
  }
  if (with_object) {
    // A 24 x 40 px block: checkered (8 px squares) over a dark bottom 16 px.
    const int x0 = 68 * kSuper;
    const double y0 = top_px * kSuper;
    for (int r = 0; r < 5; ++r) {
      for (int c = 0; c < 3; ++c) {
        const cv::Point a(x0 + c * 8 * kSuper, static_cast<int>(std::lround(y0 + r * 8 * kSuper)));
        cv::rectangle(big, cv::Rect(a, cv::Size(8 * kSuper, 8 * kSuper)),
                      r < 3 && (r + c) % 2 == 0 ? kLight : kDark, cv::FILLED);
      }
    }
  }
  cv::Mat small;
  cv::resize(big, small, cv::Size(kSize, kSize), 0, 0, cv::INTER_AREA);
  return small;
}

TEST(FrameLevel, AMaskThatLosesTheObjectsBottomAtTheContactStillBracketsIt) {
  // The object's dark bottom sinks into the ground's rows over its last 1.6 frames; the mask
  // loses it there, and its centroid slows a frame before the contact.
  for (const double phase : {0.15, 0.4, 0.65}) {  // of a frame interval, after frame 48
    const double t0 = 0.2 + phase / 240;
    Sequence seq;
    for (int i = 0; i < 12; ++i) {  // the empty scene first: the background
      seq.frames.push_back(Frame(0, false));
      seq.pts_s.push_back(i / 240.0 - 0.1);
    }
    std::vector<double> top;
    for (int i = 0; i < 96; ++i) {
      const double t = i / 240.0;
      top.push_back(Top(t, t0, 40));
      seq.frames.push_back(Frame(top.back(), true));
      seq.pts_s.push_back(t);
    }
    const int frame_e = 12 + 48;  // sequence index of the last frame before the contact
    ASSERT_LT(seq.pts_s[frame_e], t0);
    ASSERT_GT(seq.pts_s[frame_e + 1], t0);
    ForegroundOptions fo;
    fo.absorb_still_s = 0;
    const Foreground fg(seq.frames, fo, seq.pts_s);
    // The premise: the mask keeps less of the object at the contact than in the air.
    auto area = [&](int i) { return cv::countNonZero(fg.Mask(seq.frames[i], i)); };
    ASSERT_LT(area(frame_e + 1), 0.9 * area(frame_e - 6)) << phase;

    VisualCandidate c;
    c.frame = frame_e + 2;
    c.t_s = seq.pts_s[static_cast<size_t>(c.frame)];
    c.centroid = {80, top[50] + 20};
    c.box = cv::Rect(68, static_cast<int>(top[50]), 24, 40);
    c.speed_px_s = kVIn;
    const FrameLevelResult f = FrameLocalizer().Localize(seq, fg, c);
    ASSERT_TRUE(f.ok) << f.why;
    EXPECT_EQ(f.frame_e, frame_e) << phase;
    EXPECT_EQ(f.frame_s, frame_e + 1) << phase;
    // By the centroids alone the lost bottom reads as the object stopping early.
    FrameLevelOptions centroids;
    centroids.matched_heights = false;
    const FrameLevelResult plain = FrameLocalizer(centroids).Localize(seq, fg, c);
    EXPECT_TRUE(!plain.ok || plain.frame_e != frame_e)
        << phase << ": the drawn clip no longer shows what matched heights are for";
  }
}

}  // namespace
}  // namespace avd::pipeline
