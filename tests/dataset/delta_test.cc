// The composite rule of a delta sequence (dataset/delta.h) and its HDF5 round trip.
#include "libavd/dataset/delta.h"

#include <gtest/gtest.h>

#include "libavd/dataset/h5.h"
#include "support/test_support.h"

namespace avd::dataset {
namespace {

PastedObject Square(int label, int frame0, cv::Point at, int alpha) {
  PastedObject o;
  o.label = label;
  o.frame0 = frame0;
  for (int i = 0; i < 3; ++i) {
    o.rgba.emplace_back(4, 4, CV_8UC4, cv::Scalar(200, 100, 50, alpha));
    o.xy.push_back(at + cv::Point(i, 0));  // moves right by one pixel a frame
  }
  return o;
}

TEST(Delta, HardAlphaCopiesThePatchAndLeavesTheRest) {
  Delta d;
  d.objects.push_back(Square(2, 5, {2, 3}, 255));
  cv::Mat rgb(10, 12, CV_8UC3, cv::Scalar(10, 20, 30));
  const cv::Mat before = rgb.clone();
  ComposeFrame(d, 4, &rgb);  // before the object's first frame: untouched
  EXPECT_EQ(cv::norm(rgb, before, cv::NORM_INF), 0);
  ComposeFrame(d, 6, &rgb);  // its second patch, at x = 3
  EXPECT_EQ(rgb.at<cv::Vec3b>(3, 3), cv::Vec3b(200, 100, 50));
  EXPECT_EQ(rgb.at<cv::Vec3b>(6, 6), cv::Vec3b(200, 100, 50));
  EXPECT_EQ(rgb.at<cv::Vec3b>(3, 2), cv::Vec3b(10, 20, 30));  // left of the patch
  EXPECT_EQ(rgb.at<cv::Vec3b>(7, 3), cv::Vec3b(10, 20, 30));  // below it
}

TEST(Delta, PartialAlphaFollowsTheIntegerRule) {
  Delta d;
  d.objects.push_back(Square(2, 0, {0, 0}, 64));
  cv::Mat rgb(4, 4, CV_8UC3, cv::Scalar(10, 20, 30));
  ComposeFrame(d, 0, &rgb);
  // (base·(255 − α) + rgb·α + 127) / 255, per channel.
  EXPECT_EQ(rgb.at<cv::Vec3b>(1, 1)[0], (10 * 191 + 200 * 64 + 127) / 255);
  EXPECT_EQ(rgb.at<cv::Vec3b>(1, 1)[2], (30 * 191 + 50 * 64 + 127) / 255);
  // Under 128 the mask keeps what it had.
  cv::Mat mask = cv::Mat::ones(4, 4, CV_8U);
  ComposeMask(d, 0, &mask);
  EXPECT_EQ(cv::countNonZero(mask == 1), 16);
}

TEST(Delta, LaterObjectsCoverEarlierOnesAndTheFrameCutsPatches) {
  Delta d;
  d.objects.push_back(Square(2, 0, {0, 0}, 255));
  d.objects.push_back(Square(3, 0, {2, 2}, 255));
  d.objects.push_back(Square(4, 0, {8, 8}, 255));  // reaches past the 10 x 10 frame
  cv::Mat mask = cv::Mat::zeros(10, 10, CV_8U);
  ComposeMask(d, 0, &mask);
  EXPECT_EQ(cv::countNonZero(mask == 2), 16 - 4);  // its corner under object 3
  EXPECT_EQ(cv::countNonZero(mask == 3), 16);
  EXPECT_EQ(cv::countNonZero(mask == 4), 4);  // only the 2 x 2 inside the frame
}

TEST(Delta, AudioAddsEachSoundThenScales) {
  Delta d;
  d.sounds.push_back({2, 0.5, {1.0f, 2.0f, 3.0f}, {}});
  d.sounds.push_back({4, 1.0, {1.0f, 1.0f, 1.0f, 1.0f}, {}});  // past the end: cut there
  d.audio_scale = 0.5;
  std::vector<float> a(6, 0.25f);
  ComposeAudio(d, &a);
  const std::vector<float> want = {0.125f, 0.125f, 0.375f, 0.625f, 1.375f, 0.625f};
  ASSERT_EQ(a.size(), want.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_FLOAT_EQ(a[i], want[i]) << i;
}

TEST(Delta, HdfRoundTripKeepsEveryPatchSoundAndOrder) {
  test::TempDir dir;
  Delta d;
  for (int k = 0; k < 12; ++k) d.objects.push_back(Square(2 + k, k, {k, 1}, 255 - k));
  d.sounds.push_back({7, 0.75, {0.1f, -0.2f, 0.3f}, {{"source", "s.clip_001"}}});
  d.audio_scale = 0.8;
  const auto path = dir / "delta.h5";
  {
    h5::Handle f = h5::CreateFile(path);
    WriteDelta(f.get(), d, 1);
  }
  h5::Handle f = h5::OpenFile(path);
  const Delta back = ReadDelta(f.get(), "delta.h5");
  ASSERT_EQ(back.objects.size(), d.objects.size());
  for (size_t k = 0; k < d.objects.size(); ++k) {  // "010" sorts after "009": order kept
    EXPECT_EQ(back.objects[k].label, d.objects[k].label);
    EXPECT_EQ(back.objects[k].frame0, d.objects[k].frame0);
    EXPECT_EQ(back.objects[k].xy, d.objects[k].xy);
    for (size_t i = 0; i < d.objects[k].rgba.size(); ++i)
      EXPECT_EQ(cv::norm(back.objects[k].rgba[i], d.objects[k].rgba[i], cv::NORM_INF), 0);
  }
  ASSERT_EQ(back.sounds.size(), 1u);
  EXPECT_EQ(back.sounds[0].offset, 7);
  EXPECT_EQ(back.sounds[0].gain, 0.75);
  EXPECT_EQ(back.sounds[0].samples, d.sounds[0].samples);
  EXPECT_EQ(back.audio_scale, 0.8);
}

}  // namespace
}  // namespace avd::dataset
