#include "libavd/stereo/depth_map.h"

#include <gtest/gtest.h>

#include <cmath>

#include "libavd/core/error.h"
#include "support/test_support.h"

namespace avd::stereo {
namespace {

cv::Mat Ramp() {
  cv::Mat d(40, 60, CV_32F);
  for (int y = 0; y < d.rows; ++y) {
    for (int x = 0; x < d.cols; ++x)
      d.at<float>(y, x) = static_cast<float>(0.5 + 0.7 * x + 0.01 * y);
  }
  d.at<float>(3, 4) = std::numeric_limits<float>::quiet_NaN();
  d.at<float>(5, 6) = 80.0f;  // past a 16-bit PNG's 65.535 m
  return d;
}

TEST(DepthMap, Png16RoundTripInMillimetres) {
  test::TempDir dir;
  const cv::Mat d = Ramp();
  WriteDepthPng16(dir / "d.png", d);
  const cv::Mat r = ReadDepthMap(dir / "d.png");
  ASSERT_EQ(r.size(), d.size());
  EXPECT_TRUE(std::isnan(r.at<float>(3, 4)));
  EXPECT_NEAR(r.at<float>(5, 6), 65.535, 1e-5);
  EXPECT_NEAR(r.at<float>(10, 20), d.at<float>(10, 20), 0.0005 + 1e-6);
}

TEST(DepthMap, PfmRoundTripIsExact) {
  test::TempDir dir;
  const cv::Mat d = Ramp();
  WriteDepthPfm(dir / "d.pfm", d);
  const cv::Mat r = ReadDepthMap(dir / "d.pfm");
  EXPECT_EQ(r.at<float>(10, 20), d.at<float>(10, 20));
  EXPECT_EQ(r.at<float>(39, 59), d.at<float>(39, 59));
  EXPECT_TRUE(std::isnan(r.at<float>(3, 4)));
}

TEST(DepthMap, RealKinectTiff) {
  const cv::Mat r = ReadDepthMap(test::DataPath("kinect_depth_mm.tiff"));
  EXPECT_EQ(r.cols, 640);
  EXPECT_EQ(r.rows, 480);
  int valid = 0;
  for (int y = 0; y < r.rows; ++y) {
    for (int x = 0; x < r.cols; ++x) valid += std::isfinite(r.at<float>(y, x)) ? 1 : 0;
  }
  EXPECT_GT(valid, 100000) << "a Kinect map is mostly valid";
  const DepthSample s = SampleDepth(r, 320, 240, 3);
  EXPECT_GT(s.valid, 0);
  EXPECT_GT(s.depth_m, 0.3);
  EXPECT_LT(s.depth_m, 10.0);
}

TEST(DepthMap, SampleIgnoresInvalidPixelsAndOutliers) {
  cv::Mat d(11, 11, CV_32F, cv::Scalar(5.0f));
  d.at<float>(5, 5) = std::numeric_limits<float>::quiet_NaN();
  d.at<float>(4, 4) = 50.0f;
  const DepthSample s = SampleDepth(d, 5, 5, 2);
  EXPECT_EQ(s.valid, 24);
  EXPECT_FLOAT_EQ(static_cast<float>(s.depth_m), 5.0f);
  EXPECT_TRUE(std::isnan(SampleDepth(d, 100, 100, 2).depth_m));
  EXPECT_THROW(ReadDepthMap("/nonexistent/d.png"), Error);
}

}  // namespace
}  // namespace avd::stereo
