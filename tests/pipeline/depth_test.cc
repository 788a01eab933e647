// The depth formula of paper §III (pipeline/depth.cc) and its inverse.
#include "libavd/pipeline/depth.h"

#include <gtest/gtest.h>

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

}  // namespace
}  // namespace avd::pipeline
