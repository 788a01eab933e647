// Depth metrics (paper Table III; monodepth2/KITTI definitions).
#pragma once

#include <nlohmann/json.hpp>
#include <vector>

#include "libavd/core/stats.h"  // Median, Percentile, Mean: the reports' statistics

namespace avd::eval {

struct DepthMetrics {
  int n = 0;
  double abs_err_m = 0;  // mean |d - d*|
  double abs_rel = 0;    // mean |d - d*| / d*  (a fraction; reports print %)
  double sq_rel = 0;     // mean (d - d*)^2 / d*
  double rmse_m = 0;     // sqrt(mean (d - d*)^2)
  double rmse_log = 0;   // sqrt(mean (ln d - ln d*)^2)
  double median_abs_err_m = 0;
  double delta1 = 0, delta2 = 0, delta3 = 0;  // share with max(d/d*, d*/d) < 1.25, 1.25^2, 1.25^3
  double within_1pct = 0, within_5pct = 0, within_10pct = 0;  // share with |d - d*| / d* below
  nlohmann::json ToJson() const;
};

// `pred` and `truth` pair up; a non-positive prediction counts as the worst case in the ratio
// measures and is clamped to 1 mm in the logarithm.
DepthMetrics ComputeDepthMetrics(const std::vector<double>& pred, const std::vector<double>& truth);

}  // namespace avd::eval
