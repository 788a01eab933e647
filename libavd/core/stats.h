// The small statistics every stage uses, defined once: medians, percentiles, a mean, a weighted
// median, the distance bins of the paper's tables (§VI: close / mid / far), and constants.
//
// Two medians, on purpose. Median() is the textbook one (the mean of the two middle values of an
// even count), for figures and fits. UpperMedian() is the value at index n/2 of the sorted data:
// always one of the samples (integers stay integers), O(n) in place, for robust levels inside
// loops (background levels, area and spread gates) where the choice between the two middle values
// is immaterial and speed is not.
#pragma once

#include <algorithm>
#include <cstddef>
#include <numbers>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace avd {

inline constexpr double kPi = std::numbers::pi;
// 1.4826 × the median absolute deviation estimates σ of normally distributed data.
inline constexpr double kMadToSigma = 1.4826;

// The median: the middle value, or the mean of the two middle ones for an even count; NaN when
// empty. Computed as Percentile(v, 50), to the last bit.
double Median(std::vector<double> v);

// The p-th percentile (p in [0, 100]) with linear interpolation between closest ranks (numpy's
// default); NaN when empty.
double Percentile(std::vector<double> v, double p);

// The arithmetic mean; NaN when empty.
double Mean(const std::vector<double>& v);

// The smallest value whose cumulative weight reaches half the total (values sorted ascending);
// NaN when empty. Weights are non-negative.
double WeightedMedian(std::vector<std::pair<double, double>> value_weight);

// The element at index n/2 of the sorted values (the larger middle one of an even count),
// reordering `v` in place (std::nth_element). `v` must not be empty.
template <class T>
T UpperMedian(std::span<T> v) {
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
template <class T>
T UpperMedian(std::vector<T>& v) {
  return UpperMedian(std::span<T>(v));
}

// Distance bins given by ascending edges in metres: bin k holds ranges in [edges[k-1], edges[k]),
// the first bin everything below edges[0], the last everything from edges.back() on. Two edges
// (the default 10, 30 m) name the bins as the paper does: close, mid, far; any other count names
// them bin0, bin1, .... A range that is not finite (no lidar) is in no bin: "unknown".
class RangeBins {
 public:
  // Throws a usage avd::Error (component `component`) unless Valid(edges_m).
  explicit RangeBins(std::vector<double> edges_m, std::string_view component = "core.stats");
  static bool Valid(const std::vector<double>& edges_m);  // finite, non-empty, ascending

  const std::vector<double>& edges_m() const { return edges_m_; }
  const std::vector<std::string>& names() const { return names_; }
  size_t Index(double range_m) const;  // edges_m().size() + 1 bins; not for NaN
  std::string NameOf(double range_m) const;

 private:
  std::vector<double> edges_m_;
  std::vector<std::string> names_;
};

}  // namespace avd
