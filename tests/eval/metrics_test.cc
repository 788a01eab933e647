// The monodepth2/KITTI depth metrics (eval/metrics.cc) against hand-computed values.
#include "libavd/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace avd::eval {
namespace {

TEST(Metrics, KittiFormulasOnHandValues) {
  // pred {10, 20, 5, 2.6}, truth {11, 18, 5, 2}: the monodepth2 compute_errors by hand.
  const std::vector<double> pred = {10, 20, 5, 2.6}, truth = {11, 18, 5, 2};
  const DepthMetrics m = ComputeDepthMetrics(pred, truth);
  EXPECT_EQ(m.n, 4);
  EXPECT_NEAR(m.abs_err_m, (1 + 2 + 0 + 0.6) / 4, 1e-12);
  EXPECT_NEAR(m.abs_rel, (1.0 / 11 + 2.0 / 18 + 0 + 0.6 / 2) / 4, 1e-12);
  EXPECT_NEAR(m.sq_rel, (1.0 / 11 + 4.0 / 18 + 0 + 0.36 / 2) / 4, 1e-12);
  EXPECT_NEAR(m.rmse_m, std::sqrt((1 + 4 + 0 + 0.36) / 4), 1e-12);
  const double l1 = std::log(10.0 / 11), l2 = std::log(20.0 / 18), l4 = std::log(2.6 / 2);
  EXPECT_NEAR(m.rmse_log, std::sqrt((l1 * l1 + l2 * l2 + l4 * l4) / 4), 1e-12);
  // max(d/d*, d*/d): 1.1, 1.111, 1, 1.3 -> three of four under 1.25, all under 1.5625.
  EXPECT_DOUBLE_EQ(m.delta1, 0.75);
  EXPECT_DOUBLE_EQ(m.delta2, 1.0);
  EXPECT_DOUBLE_EQ(m.delta3, 1.0);
  // Relative errors 9.1%, 11.1%, 0, 30%.
  EXPECT_DOUBLE_EQ(m.within_1pct, 0.25);
  EXPECT_DOUBLE_EQ(m.within_5pct, 0.25);
  EXPECT_DOUBLE_EQ(m.within_10pct, 0.5);
  EXPECT_NEAR(m.median_abs_err_m, 0.8, 1e-12);  // of {0, 0.6, 1, 2}
}

TEST(Metrics, EmptyAndNonPositive) {
  const DepthMetrics e = ComputeDepthMetrics({}, {});
  EXPECT_EQ(e.n, 0);
  EXPECT_TRUE(std::isnan(e.abs_rel));
  const DepthMetrics z = ComputeDepthMetrics({-1.0}, {10.0});
  EXPECT_DOUBLE_EQ(z.delta3, 0.0);  // a negative range is never within any ratio
  EXPECT_NEAR(z.abs_rel, 1.1, 1e-12);
}

}  // namespace
}  // namespace avd::eval
