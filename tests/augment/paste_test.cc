// The cut and the paste of one object and its sounds (augment/paste.h), on signals with known
// truth.
#include "libavd/augment/paste.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <opencv2/imgproc.hpp>

namespace avd::augment {
namespace {

// A band-limited test signal: a Gaussian-windowed 3 kHz tone centred at t0 (in samples).
double Tone(double t, double t0) {
  const double u = (t - t0) / 40.0;
  return std::exp(-u * u) * std::sin(2 * std::numbers::pi * 3000.0 * (t - t0) / 48000.0);
}

TEST(FractionalDelay, ShiftsABandLimitedSignalByTheFraction) {
  std::vector<float> x(400);
  for (size_t i = 0; i < x.size(); ++i) x[i] = static_cast<float>(Tone(double(i), 200));
  for (double frac : {0.25, 0.5, 0.9}) {
    const std::vector<float> y = FractionalDelay(x, frac, 16);
    ASSERT_EQ(y.size(), x.size() + 32);
    double worst = 0;
    for (size_t m = 40; m + 40 < y.size(); ++m) {  // y[m] = x(m - 16 - frac)
      worst = std::max(worst, std::abs(y[m] - Tone(double(m) - 16 - frac, 200)));
    }
    EXPECT_LT(worst, 2e-3) << frac;  // of a unit peak
  }
}

TEST(PlaceSound, WholeSamplePositionsCopyExactlyAndFractionalOnesInterpolate) {
  SoundCut cut;
  cut.first = 0;
  for (int i = 0; i < 300; ++i) cut.samples.push_back(static_cast<float>(Tone(i, 100)));
  const dataset::PastedSound whole = PlaceSound(cut, 1000.0, 48000);
  EXPECT_EQ(whole.offset, 1000);
  EXPECT_EQ(whole.samples, cut.samples);
  const dataset::PastedSound frac = PlaceSound(cut, 1000.4, 48000);
  EXPECT_EQ(frac.offset, 1000 - 16);
  // The tone's centre moved from 1100 to 1100.4: sample 1100 + k holds Tone(k - 0.4).
  for (int k = -30; k <= 30; ++k) {
    const size_t at = static_cast<size_t>(1100 + k - frac.offset);
    EXPECT_NEAR(frac.samples[at], Tone(k, 0.4), 2e-3) << k;
  }
  // Cut at the audio's ends.
  const dataset::PastedSound early = PlaceSound(cut, -50.0, 48000);
  EXPECT_EQ(early.offset, 0);
  EXPECT_EQ(early.samples.size(), 250u);
  EXPECT_EQ(early.samples[0], cut.samples[50]);
  EXPECT_EQ(PlaceSound(cut, 47900.0, 48000).samples.size(), 100u);
}

TEST(CutImpactSound, StartsBeforeTheOnsetEndsAtTheDecayAndNeverAtTheNextImpact) {
  const int rate = 48000;
  std::vector<float> a(rate, 0.0f);
  for (size_t i = 0; i < a.size(); ++i)
    a[i] = 0.001f * static_cast<float>((i * 7919) % 13) - 0.006f;
  const int64_t onset = 20000;
  for (int64_t i = onset; i < onset + 4800; ++i)  // 100 ms decaying ring, 20 ms time constant
    a[size_t(i)] += static_cast<float>(0.8 * std::exp(-(i - onset) / 960.0) *
                                       std::sin(0.3 * double(i - onset)));
  const SoundCut c = CutImpactSound(a, onset, 48000, rate, 0.002, 0.005, 0.03, 0.4, 2.0);
  EXPECT_EQ(c.first, onset - 96);
  EXPECT_EQ(c.samples[96], a[onset]);       // the onset itself at full gain
  EXPECT_LT(std::abs(c.samples[0]), 1e-6);  // faded in from nothing
  const int64_t end = c.first + static_cast<int64_t>(c.samples.size());
  EXPECT_GT(end, onset + 30 * 48);  // at least min_s
  EXPECT_LT(end, onset + 4800);     // decayed into the noise before the ring's end
  // A sound heard before the audio starts or after it ends has nothing to cut.
  EXPECT_TRUE(CutImpactSound(a, -10, 48000, rate, 0.002, 0.005, 0.03, 0.4, 2.0).samples.empty());
  EXPECT_TRUE(CutImpactSound(a, 48000, 48000, rate, 0.002, 0.005, 0.03, 0.4, 2.0).samples.empty());
  // A next impact 10 ms later limits the cut.
  const SoundCut d = CutImpactSound(a, onset, onset + 480, rate, 0.002, 0.005, 0.03, 0.4, 2.0);
  EXPECT_EQ(d.first + static_cast<int64_t>(d.samples.size()), onset + 480);
}

TEST(CutObject, PatchesCarryOnlyTheMaskedPixelsAndFollowThePlacement) {
  std::map<int, cv::Mat> frames, masks;
  for (int i = 10; i < 14; ++i) {
    cv::Mat f(60, 80, CV_8UC3, cv::Scalar(9, 9, 9));
    cv::Mat m = cv::Mat::zeros(60, 80, CV_8U);
    cv::circle(m, {20 + i, 30}, 5, 1, cv::FILLED);
    f.setTo(cv::Scalar(250, 120, 30), m);
    frames[i] = f;
    masks[i] = m;
  }
  masks[9] = cv::Mat::zeros(60, 80, CV_8U);  // empty: not a patch
  Placement p;
  p.shift_frames = 5;
  p.offset_px = {7, -3};
  p.center_px = {30, 30};
  const dataset::PastedObject o = CutObject(frames, masks, p, 100, 0, 2);
  ASSERT_EQ(o.frames(), 4);
  EXPECT_EQ(o.frame0, 15);
  // Composed over an empty mask, frame 16 holds source frame 11's disc moved by (7, -3).
  dataset::Delta d;
  d.objects.push_back(o);
  cv::Mat got = cv::Mat::zeros(60, 80, CV_8U);
  dataset::ComposeMask(d, 16, &got);
  cv::Mat want = cv::Mat::zeros(60, 80, CV_8U);
  cv::circle(want, {31 + 7, 30 - 3}, 5, 2, cv::FILLED);
  EXPECT_EQ(cv::countNonZero(got != want), 0);
  // No background: every pixel outside the mask is transparent and black.
  for (const cv::Mat& patch : o.rgba) {
    std::vector<cv::Mat> ch;
    cv::split(patch, ch);
    EXPECT_EQ(cv::countNonZero((ch[3] == 0) & (ch[0] != 0)), 0);
  }
}

}  // namespace
}  // namespace avd::augment
