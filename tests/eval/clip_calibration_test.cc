// A long recording's calibration from its own events (issue 17, eval/clip_calibration.h): known
// ranges give t_hw and the drift; repeated spots give the drift alone.
#include "libavd/eval/clip_calibration.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "libavd/core/air.h"
#include "libavd/core/error.h"

namespace avd::eval {
namespace {

constexpr double kTemp = 15, kHw = 0.037, kDrift = 30e-6;

// An event at range r seen at t: heard after r (1/v - 1/c) plus the drifting offset, with
// 0.3 ms of timing scatter; boxed at (x, y).
ClipEvent At(double t, double r, double x, double y, std::mt19937_64* rng, double late_s = 0) {
  std::normal_distribution<double> jitter(0, 0.3e-3);
  ClipEvent e;
  e.t_video_s = t;
  e.t_audio_s = t + r * (1 / SpeedOfSound(kTemp) - 1 / kSpeedOfLight_m_s) + kHw + kDrift * t +
                jitter(*rng) + late_s;
  e.range_m = 0;
  e.x_px = x;
  e.y_px = y;
  e.size_px = 20;
  return e;
}

TEST(ClipCalibration, FiveKnownRangesGiveTheOffsetAndTheDrift) {
  std::mt19937_64 rng(3);
  std::vector<ClipEvent> ev;
  std::vector<KnownEvent> known;
  for (int k = 0; k < 5; ++k) {
    const double t = 60 + 120.0 * k, r = 8 + 3.0 * k;
    ev.push_back(At(t, r, 100, 100, &rng));
    known.push_back({t + 0.01, r});  // noted to within a hundredth of a second
  }
  ev.push_back(At(300, 10, 50, 50, &rng));  // an event nobody measured
  ClipCalibrateOptions o;
  o.temperature_c = kTemp;
  const CalibrationResult c = CalibrateFromKnown(ev, known, o);
  EXPECT_TRUE(c.drift.value("fitted", false)) << c.drift.dump();
  EXPECT_EQ(c.drift["matched"].get<int>(), 5);
  EXPECT_NEAR(c.calibration.drift_ppm, 30, 1.0);
  EXPECT_EQ(c.calibration.t_ref_s, 300) << "the known events' median time";
  // The offset line, from start to end (five events of 0.3 ms scatter: 0.15 ms at their middle).
  for (const double t : {0.0, 300.0, 600.0}) {
    EXPECT_NEAR(c.calibration.OffsetAt("", "", t), kHw + kDrift * t, t == 300 ? 0.5e-3 : 0.8e-3)
        << t;
  }
  // Two known events over 20 s: t_hw, and no drift with the reason.
  const CalibrationResult few = CalibrateFromKnown(ev, {known[0], known[1]}, o);
  EXPECT_FALSE(few.drift.value("fitted", true));
  EXPECT_NE(few.drift["reason"].get<std::string>().find("3 events"), std::string::npos);
  EXPECT_EQ(few.calibration.drift_ppm, 0);
  // None near: an error that says so.
  EXPECT_THROW(CalibrateFromKnown(ev, {{5.0, 10.0}}, o), Error);
}

TEST(ClipCalibration, RepeatedSpotsGiveTheDriftWithoutAnyRange) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> when(0, 600), where(200, 400);
  std::vector<ClipEvent> ev;
  // Three anchors at 9, 14 and 20 m, 25 first contacts each, at their own place in the frame;
  // bounces land anywhere at other ranges; one in ten sounds is a mismatched one 30 ms late.
  const double spots[3][3] = {{9, 100, 300}, {14, 300, 250}, {20, 500, 220}};
  for (int i = 0; i < 75; ++i) {
    const double* s = spots[i % 3];
    ev.push_back(At(when(rng), s[0], s[1], s[2], &rng, i % 10 == 0 ? 0.03 : 0.0));
    ev.push_back(At(when(rng), 5 + when(rng) / 30, where(rng) + 200, where(rng) - 150, &rng));
  }
  std::sort(ev.begin(), ev.end(),
            [](const ClipEvent& a, const ClipEvent& b) { return a.t_video_s < b.t_video_s; });
  ClipCalibrateOptions o;
  o.temperature_c = kTemp;
  o.t_hw_s = 0.04;
  const CalibrationResult c = SelfCalibrateDrift(ev, o);
  ASSERT_TRUE(c.drift.value("fitted", false)) << c.drift.dump();
  EXPECT_NEAR(c.calibration.drift_ppm, 30, 1.0) << c.drift.dump();
  EXPECT_EQ(c.calibration.t_hw_s, 0.04) << "t_hw as given";
  EXPECT_GE(c.drift["spots"].get<int>(), 3);
  EXPECT_GE(c.drift["outliers"].get<int>(), 5) << "the late sounds are dropped";
  EXPECT_GT(c.drift["stderr_ppm"].get<double>(), 0);
  // Its uncertainty: bounces that land near a spot at another range stay in within 10 ms.
  EXPECT_LT(c.drift["stderr_ppm"].get<double>(), 2);
  EXPECT_LT(std::abs(c.calibration.drift_ppm - 30), 3 * c.drift["stderr_ppm"].get<double>());
  // Events that never repeat at one place: no drift, and why.
  std::vector<ClipEvent> scattered;
  for (int i = 0; i < 20; ++i) scattered.push_back(At(30.0 * i, 10, 40.0 * i, 10, &rng));
  const CalibrationResult none = SelfCalibrateDrift(scattered, o);
  EXPECT_FALSE(none.drift.value("fitted", true));
  EXPECT_TRUE(none.drift.contains("reason"));
}

}  // namespace
}  // namespace avd::eval
