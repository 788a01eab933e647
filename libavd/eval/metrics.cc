#include "libavd/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "libavd/core/json.h"

namespace avd::eval {

nlohmann::json DepthMetrics::ToJson() const {
  const auto num = avd::json::NumberOrNull;
  return {{"n", n},
          {"abs_err_m", num(abs_err_m)},
          {"abs_rel", num(abs_rel)},
          {"sq_rel", num(sq_rel)},
          {"rmse_m", num(rmse_m)},
          {"rmse_log", num(rmse_log)},
          {"median_abs_err_m", num(median_abs_err_m)},
          {"delta1", num(delta1)},
          {"delta2", num(delta2)},
          {"delta3", num(delta3)},
          {"within_1pct", num(within_1pct)},
          {"within_5pct", num(within_5pct)},
          {"within_10pct", num(within_10pct)}};
}

DepthMetrics ComputeDepthMetrics(const std::vector<double>& pred,
                                 const std::vector<double>& truth) {
  DepthMetrics m;
  const size_t n = std::min(pred.size(), truth.size());
  m.n = static_cast<int>(n);
  if (n == 0) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    m.abs_err_m = m.abs_rel = m.sq_rel = m.rmse_m = m.rmse_log = m.median_abs_err_m = nan;
    m.delta1 = m.delta2 = m.delta3 = m.within_1pct = m.within_5pct = m.within_10pct = nan;
    return m;
  }
  std::vector<double> abs_err;
  double sq = 0, sq_log = 0;
  for (size_t i = 0; i < n; ++i) {
    const double d = pred[i], g = truth[i];
    const double e = std::abs(d - g);
    abs_err.push_back(e);
    m.abs_err_m += e;
    m.abs_rel += e / g;
    m.sq_rel += (d - g) * (d - g) / g;
    sq += (d - g) * (d - g);
    const double dl = std::log(std::max(d, 1e-3)) - std::log(g);
    sq_log += dl * dl;
    const double ratio = d > 0 ? std::max(d / g, g / d) : std::numeric_limits<double>::infinity();
    m.delta1 += ratio < 1.25;
    m.delta2 += ratio < 1.25 * 1.25;
    m.delta3 += ratio < 1.25 * 1.25 * 1.25;
    m.within_1pct += e / g < 0.01;
    m.within_5pct += e / g < 0.05;
    m.within_10pct += e / g < 0.10;
  }
  const double dn = static_cast<double>(n);
  m.abs_err_m /= dn;
  m.abs_rel /= dn;
  m.sq_rel /= dn;
  m.rmse_m = std::sqrt(sq / dn);
  m.rmse_log = std::sqrt(sq_log / dn);
  m.median_abs_err_m = Median(abs_err);
  m.delta1 /= dn;
  m.delta2 /= dn;
  m.delta3 /= dn;
  m.within_1pct /= dn;
  m.within_5pct /= dn;
  m.within_10pct /= dn;
  return m;
}

}  // namespace avd::eval
