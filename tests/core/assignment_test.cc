// MinCostAssignment (core/assignment.cc) against an exhaustive search, and its refusals.
#include "libavd/core/assignment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <vector>

#include "libavd/core/error.h"
#include "libavd/core/splitmix.h"

namespace avd {
namespace {

using Matrix = std::vector<std::vector<double>>;

double Total(const Matrix& c, const std::vector<int>& pick) {
  double s = 0;
  for (size_t r = 0; r < c.size(); ++r) s += c[r][static_cast<size_t>(pick[r])];
  return s;
}

// The least total over every injective choice of columns (m!/(m-n)! of them).
double Exhaustive(const Matrix& c) {
  const size_t n = c.size(), m = c[0].size();
  std::vector<int> cols(m);
  std::iota(cols.begin(), cols.end(), 0);
  double best = std::numeric_limits<double>::infinity();
  do {
    double s = 0;
    for (size_t r = 0; r < n; ++r) s += c[r][static_cast<size_t>(cols[r])];
    best = std::min(best, s);
  } while (std::next_permutation(cols.begin(), cols.end()));
  return best;
}

TEST(MinCostAssignment, MatchesExhaustiveSearch) {
  uint64_t state = 7;
  for (int trial = 0; trial < 200; ++trial) {
    const size_t n = 1 + SplitMix64(&state) % 5;
    const size_t m = n + SplitMix64(&state) % 3;
    Matrix c(n, std::vector<double>(m));
    for (auto& row : c) {
      // Small integers: many ties, where a wrong search would still often find one optimum.
      for (double& v : row) v = static_cast<double>(SplitMix64(&state) % 10) - 3;
    }
    const std::vector<int> pick = MinCostAssignment(c);
    ASSERT_EQ(pick.size(), n);
    std::vector<int> sorted = pick;
    std::sort(sorted.begin(), sorted.end());
    EXPECT_EQ(std::adjacent_find(sorted.begin(), sorted.end()), sorted.end()) << "a column twice";
    for (int p : pick) {
      EXPECT_GE(p, 0);
      EXPECT_LT(p, static_cast<int>(m));
    }
    EXPECT_DOUBLE_EQ(Total(c, pick), Exhaustive(c)) << "trial " << trial;
  }
}

TEST(MinCostAssignment, GreedyIsNotEnough) {
  // The cheapest cell (row 0, column 0) is not in the best assignment.
  const Matrix c = {{1, 2}, {2, 100}};
  EXPECT_EQ(MinCostAssignment(c), (std::vector<int>{1, 0}));
}

TEST(MinCostAssignment, RefusesMoreRowsThanColumnsAndNonFiniteCosts) {
  EXPECT_TRUE(MinCostAssignment({}).empty());
  EXPECT_THROW(MinCostAssignment({{1}, {2}}), Error);
  EXPECT_THROW(MinCostAssignment({{1, 2}, {3}}), Error);
  EXPECT_THROW(MinCostAssignment({{1, std::nan("")}}), Error);
  EXPECT_THROW(MinCostAssignment({{std::numeric_limits<double>::infinity(), 0}}), Error);
}

}  // namespace
}  // namespace avd
