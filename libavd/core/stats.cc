#include "libavd/core/stats.h"

#include <cmath>
#include <limits>

#include "libavd/core/error.h"

namespace avd {
namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

double Median(std::vector<double> v) { return Percentile(std::move(v), 50.0); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  const double pos = p / 100.0 * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

double Mean(const std::vector<double>& v) {
  if (v.empty()) return kNaN;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

double WeightedMedian(std::vector<std::pair<double, double>> v) {
  if (v.empty()) return kNaN;
  std::sort(v.begin(), v.end());
  double total = 0;
  for (const auto& [x, w] : v) total += w;
  double acc = 0;
  for (const auto& [x, w] : v) {
    acc += w;
    if (acc >= 0.5 * total) return x;
  }
  return v.back().first;
}

RangeBins::RangeBins(std::vector<double> edges_m, std::string_view component)
    : edges_m_(std::move(edges_m)) {
  CheckOption(Valid(edges_m_), component, "bins_m must be finite, ascending edges in metres");
  static const char* const kPaperNames[] = {"close", "mid", "far"};
  for (size_t k = 0; k <= edges_m_.size(); ++k) {
    names_.push_back(edges_m_.size() == 2 ? kPaperNames[k] : "bin" + std::to_string(k));
  }
}

bool RangeBins::Valid(const std::vector<double>& edges_m) {
  const bool finite =
      std::all_of(edges_m.begin(), edges_m.end(), [](double e) { return std::isfinite(e); });
  return !edges_m.empty() && finite && std::is_sorted(edges_m.begin(), edges_m.end());
}

size_t RangeBins::Index(double range_m) const {
  size_t k = 0;
  while (k < edges_m_.size() && range_m >= edges_m_[k]) ++k;
  return k;
}

std::string RangeBins::NameOf(double range_m) const {
  return std::isfinite(range_m) ? names_[Index(range_m)] : "unknown";
}

}  // namespace avd
