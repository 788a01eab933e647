// The foreground (pipeline/foreground.cc): what comes to rest joins the background, so that a
// second object landing beside the first is a blob of its own; what moves never does.
#include "libavd/pipeline/foreground.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <vector>

namespace avd::pipeline {
namespace {

constexpr int kSize = 96, kSide = 12, kFrames = 240;
constexpr double kFps = 240;

// Where a square falls: from the top, reaching y = 60 at frame `land` (40 frames later), then
// lying there. -1: not in view yet.
int SquareY(int frame, int land) {
  if (frame < land - 40) return -1;
  return frame >= land ? 60 : 60 - (land - frame) * 3 / 2;
}

// A uniform grey scene; square 1 at x = 30 lands at frame 80, square 2 at x = 30 + 12 + 2 (two
// pixels beside it) lands at frame 170. Uniform squares: their insides never change while
// they fall (only the box moves).
std::vector<cv::Mat> Scene(std::vector<double>* pts) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < kFrames; ++i) {
    cv::Mat f(kSize, kSize, CV_8UC3, cv::Scalar(100, 100, 100));
    const int y1 = SquareY(i, 80), y2 = SquareY(i, 170);
    if (y1 >= 0) f(cv::Rect(30, y1, kSide, kSide)).setTo(cv::Scalar(200, 60, 60));
    if (y2 >= 0) f(cv::Rect(30 + kSide + 2, y2, kSide, kSide)).setTo(cv::Scalar(60, 200, 60));
    frames.push_back(f);
    pts->push_back(i / kFps);
  }
  return frames;
}

TEST(Foreground, WhatComesToRestJoinsTheBackground) {
  std::vector<double> pts;
  const std::vector<cv::Mat> frames = Scene(&pts);
  const Foreground fg(frames, {}, pts);
  EXPECT_GE(fg.absorptions(), 2);  // each square, once at rest
  // Falling, square 1 is foreground in full (its unchanging inside is not taken for rest).
  for (int i = 45; i < 80; i += 5) {
    const std::vector<Blob> b = Blobs(fg.Mask(frames[static_cast<size_t>(i)], i), 4);
    ASSERT_EQ(b.size(), 1u) << "frame " << i;
    EXPECT_NEAR(b[0].area, kSide * kSide, 4) << "frame " << i;  // the opening rounds corners
  }
  // At rest for longer than absorb_still_s (0.15 s: 36 frames), it is background.
  const cv::Vec3b at_rest = fg.BackgroundAt(140).at<cv::Vec3b>(66, 36);
  EXPECT_EQ(at_rest, cv::Vec3b(200, 60, 60));
  EXPECT_EQ(fg.BackgroundAt(60).at<cv::Vec3b>(66, 36), cv::Vec3b(100, 100, 100));
  // Square 2 lands two pixels beside it: a blob of its own, the size of the square.
  const std::vector<Blob> landing = Blobs(fg.Mask(frames[170], 170), 4);
  ASSERT_EQ(landing.size(), 1u);
  EXPECT_NEAR(landing[0].area, kSide * kSide, 4);
  EXPECT_EQ(landing[0].box.x, 30 + kSide + 2);
}

// The background's median computed side by side is the one computed in turn, byte for byte,
// on frames whose every pixel differs (noise: no two chunks see the same values).
TEST(Foreground, TheMedianSideBySideIsTheMedianInTurn) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < 30; ++i) {
    frames.emplace_back(37, 53, CV_8UC3);
    cv::randu(frames.back(), 0, 256);
  }
  const Foreground one(frames, {}, {}, 1), two(frames, {}, {}, 2), three(frames, {}, {}, 3);
  EXPECT_EQ(cv::norm(one.BackgroundAt(0), two.BackgroundAt(0), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(one.BackgroundAt(0), three.BackgroundAt(0), cv::NORM_INF), 0.0);
  EXPECT_GT(cv::norm(one.BackgroundAt(0), frames[0], cv::NORM_INF), 0.0) << "a median, not a copy";
}

TEST(Foreground, WithoutAbsorptionTwoNeighboursAreOneBlob) {
  std::vector<double> pts;
  const std::vector<cv::Mat> frames = Scene(&pts);
  ForegroundOptions o;
  o.absorb_still_s = 0;  // the first frames' background throughout
  const Foreground fg(frames, o, pts);
  EXPECT_EQ(fg.absorptions(), 0);
  const std::vector<Blob> landing = Blobs(fg.Mask(frames[170], 170), 4);
  ASSERT_EQ(landing.size(), 1u);  // closed over the two-pixel gap: both squares, one blob
  EXPECT_GT(landing[0].area, 2 * kSide * kSide);
}

}  // namespace
}  // namespace avd::pipeline
