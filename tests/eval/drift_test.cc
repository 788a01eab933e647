// The drift fit of avd-eval calibrate --fit-drift (issue 17): a Theil-Sen line through offsets
// against time holds its slope where a tenth of the pairs are mismatched sounds tens of ms off.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "libavd/eval/runner.h"

namespace avd::eval {
namespace {

TEST(Drift, TheilSenKeepsTheSlopeThroughOutliers) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> jitter(0, 0.2e-3);  // the offsets' scatter: 0.2 ms
  std::uniform_real_distribution<double> when(0, 600), off(0.02, 0.08);
  std::vector<double> t, y;
  for (int i = 0; i < 200; ++i) {
    // 30 ppm from a 37 ms offset; every 10th a mismatched sound 20-80 ms late, all of them in
    // the last 100 s (a noisy stretch of the recording).
    const bool bad = i % 10 == 0;
    t.push_back(bad ? 500 + when(rng) / 6 : when(rng));
    y.push_back(0.037 + 30e-6 * t.back() + jitter(rng) + (bad ? off(rng) : 0.0));
  }
  EXPECT_NEAR(TheilSenSlope(t, y) * 1e6, 30.0, 1.0);
  // Least squares would not: the late outliers pull it by far more than a ppm.
  double tm = 0, ym = 0;
  for (size_t i = 0; i < t.size(); ++i) tm += t[i] / 200, ym += y[i] / 200;
  double sty = 0, stt = 0;
  for (size_t i = 0; i < t.size(); ++i)
    sty += (t[i] - tm) * (y[i] - ym), stt += (t[i] - tm) * (t[i] - tm);
  EXPECT_GT(std::abs(sty / stt * 1e6 - 30.0), 1.0);
  // Past 200 points the pairs are sampled: the same answer.
  for (int i = 0; i < 800; ++i) {
    t.push_back(when(rng));
    y.push_back(0.037 + 30e-6 * t.back() + jitter(rng));
  }
  EXPECT_NEAR(TheilSenSlope(t, y) * 1e6, 30.0, 1.0);
  EXPECT_TRUE(std::isnan(TheilSenSlope({1.0, 1.0}, {0.0, 1.0})));
}

}  // namespace
}  // namespace avd::eval
