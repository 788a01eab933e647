// The depth formula of paper §III (pipeline/depth.cc) and its inverse.
#include "libavd/pipeline/depth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <tuple>

namespace avd::pipeline {
namespace {

TEST(Depth, FormulaAndInverse) {
  // d = c·v·T/(c − v) with T = t_audio − t_video − t_hw.
  const double v = SpeedOfSound(20.0);
  const double t = 0.1;
  const double expect = kSpeedOfLight_m_s * v * t / (kSpeedOfLight_m_s - v);
  EXPECT_NEAR(RangeFromTimes(1.0, 1.0 + t + 0.03, 0.03, 20.0), expect, 1e-9);
  EXPECT_NEAR(expect, 34.321, 0.01);  // 1 ms = 0.34 m
  // OffsetFor inverts it.
  const double off = OffsetFor(1.0, 1.2, 25.0, 10.0);
  EXPECT_NEAR(RangeFromTimes(1.0, 1.2, off, 10.0), 25.0, 1e-9);
  EXPECT_LT(RangeFromTimes(1.0, 0.99, 0.0, 20.0), 0.0);  // sound before light: no range
}

TEST(Depth, TheLatestContactASoundAllowsIsAtTheLeastRange) {
  for (const double t_hw : {-0.02, 0.0, 0.048}) {
    const double t = LatestContact(1.25, t_hw, 0.5, 14.8);
    EXPECT_NEAR(RangeFromTimes(t, 1.25, t_hw, 14.8), 0.5, 1e-9);
    EXPECT_LT(RangeFromTimes(t + 1e-4, 1.25, t_hw, 14.8), 0.5);  // later: nearer than allowed
  }
}

TEST(Depth, RangeFromApparentSizeIsThePinholeOverTheSizes) {
  // A 20 cm ball 5 m ahead of a 1000 px camera is 40 px wide; sizes 2-60 cm give 0.5-15 m.
  const cv::Rect on_axis(480, 340, 40, 38);  // centre (500, 359): on the axis
  auto [lo, hi] = RangeFromApparentSize(on_axis, 1000, cv::Point2d(500, 359), 0.02, 0.6);
  EXPECT_NEAR(lo, 0.5, 1e-9);
  EXPECT_NEAR(hi, 15.0, 1e-9);
  // Off axis the ray is longer: at (500 + 750, 359) the range is 1.25 × the depth.
  std::tie(lo, hi) =
      RangeFromApparentSize(on_axis + cv::Point(750, 0), 1000, cv::Point2d(500, 359), 0.02, 0.6);
  EXPECT_NEAR(hi, 15.0 * 1.25, 1e-9);
  // A crop's principal point may lie outside it (negative coordinates): still the axis.
  std::tie(lo, hi) =
      RangeFromApparentSize(cv::Rect(10, 10, 40, 38), 1000, cv::Point2d(-720, 29), 0.02, 0.6);
  EXPECT_NEAR(hi, 15.0 * 1.25, 1e-9);
  // The longer side counts (a falling box seen from its edge), and a twice-as-far object looks
  // half as large.
  std::tie(lo, hi) =
      RangeFromApparentSize(cv::Rect(480, 340, 10, 20), 1000, std::nullopt, 0.02, 0.6);
  EXPECT_NEAR(hi, 30.0, 1e-9);
  // No focal length or no box: no bound.
  std::tie(lo, hi) = RangeFromApparentSize(on_axis, 0, cv::Point2d(500, 359), 0.02, 0.6);
  EXPECT_EQ(lo, 0.0);
  EXPECT_TRUE(std::isinf(hi));
  std::tie(lo, hi) = RangeFromApparentSize(cv::Rect(), 1000, cv::Point2d(500, 359), 0.02, 0.6);
  EXPECT_TRUE(std::isinf(hi));
}

}  // namespace
}  // namespace avd::pipeline
