#include "libavd/core/stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "libavd/core/error.h"

namespace avd {
namespace {

TEST(Median, OddEvenAndEmpty) {
  EXPECT_DOUBLE_EQ(Median({5, 1, 3}), 3.0);
  EXPECT_DOUBLE_EQ(Median({4, 1, 3, 2}), 2.5);  // the mean of the two middle values
  EXPECT_TRUE(std::isnan(Median({})));
  EXPECT_DOUBLE_EQ(Median({7}), 7.0);
}

TEST(Median, IsPercentile50ToTheLastBit) {
  const std::vector<double> v = {0.1, 0.7, 0.30000000000000004, 1e-9, 12.5, 3.25};
  EXPECT_EQ(Median(v), Percentile(v, 50));
}

TEST(Percentile, InterpolatesBetweenRanks) {
  EXPECT_NEAR(Percentile({1, 2, 3, 4}, 90), 3.7, 1e-12);  // numpy.percentile's default
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 0), 1.0);
  EXPECT_DOUBLE_EQ(Percentile({4, 1, 3, 2}, 100), 4.0);
  EXPECT_TRUE(std::isnan(Percentile({}, 50)));
}

TEST(Mean, ValuesAndEmpty) {
  EXPECT_DOUBLE_EQ(Mean({1, 2, 6}), 3.0);
  EXPECT_TRUE(std::isnan(Mean({})));
}

TEST(UpperMedian, TakesTheLargerMiddleSampleAndKeepsTheType) {
  std::vector<int64_t> even = {40, 10, 30, 20};
  EXPECT_EQ(UpperMedian(even), 30);  // index 2 of 10 20 30 40
  std::vector<uint8_t> odd = {9, 200, 3};
  EXPECT_EQ(UpperMedian(odd), 9);
  std::vector<double> one = {2.5};
  EXPECT_EQ(UpperMedian(one), 2.5);
}

TEST(WeightedMedian, HalfTheWeight) {
  EXPECT_DOUBLE_EQ(WeightedMedian({{1, 1}, {2, 1}, {3, 1}}), 2.0);
  EXPECT_DOUBLE_EQ(WeightedMedian({{1, 1}, {2, 1}, {10, 5}}), 10.0);  // the heavy one wins
  EXPECT_DOUBLE_EQ(WeightedMedian({{3, 1}, {1, 1}}), 1.0);  // cumulative weight reaches half at 1
  EXPECT_TRUE(std::isnan(WeightedMedian({})));
}

TEST(RangeBins, PaperNamesEdgesAndUnknown) {
  const RangeBins b({10, 30});
  EXPECT_EQ(b.names(), (std::vector<std::string>{"close", "mid", "far"}));
  EXPECT_EQ(b.NameOf(9.99), "close");
  EXPECT_EQ(b.NameOf(10), "mid");  // an edge starts the next bin
  EXPECT_EQ(b.NameOf(30), "far");
  EXPECT_EQ(b.NameOf(-1), "close");
  EXPECT_EQ(b.NameOf(std::nan("")), "unknown");
  EXPECT_EQ(b.Index(29.9), 1u);
}

TEST(RangeBins, OtherCountsAreNumbered) {
  const RangeBins b({5, 10, 20});
  EXPECT_EQ(b.names(), (std::vector<std::string>{"bin0", "bin1", "bin2", "bin3"}));
  EXPECT_EQ(b.NameOf(25), "bin3");
}

TEST(RangeBins, BadEdgesAreUsageErrors) {
  for (const std::vector<double>& bad :
       {std::vector<double>{}, std::vector<double>{30, 10}, std::vector<double>{10, INFINITY}}) {
    EXPECT_FALSE(RangeBins::Valid(bad));
    try {
      RangeBins b(bad, "eval.score");
      FAIL() << "accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kUsage);
      EXPECT_NE(std::string(e.what()).find("eval.score"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace avd
