// COCO RLE against counts worked out by hand (column-major, first run background).
#include "libavd/core/rle.h"

#include <gtest/gtest.h>

#include <set>
#include <utility>

namespace avd {
namespace {

// 3 rows × 2 columns; set: (1,0), (2,0), (0,1). Column-major order: 0 1 1 | 1 0 0.
bool Pixel(int y, int x) { return (x == 0 && y >= 1) || (x == 1 && y == 0); }

TEST(Rle, EncodesColumnMajorRunsFromBackground) {
  EXPECT_EQ(RleEncode(3, 2, Pixel), (std::vector<int64_t>{1, 3, 2}));
  EXPECT_EQ(RleEncode(3, 2, [](int y, int x) { return y == 0 && x == 0; }),
            (std::vector<int64_t>{0, 1, 5}))
      << "an object at the first pixel starts with an empty background run";
  EXPECT_EQ(RleEncode(3, 2, [](int, int) { return false; }), (std::vector<int64_t>{6}));
  // A skipped column is background, whatever is_set would say of it.
  EXPECT_EQ(RleEncode(
                3, 2, [](int, int) { return true; }, [](int x) { return x == 1; }),
            (std::vector<int64_t>{0, 3, 3}));
}

TEST(Rle, DecodesWhatItEncodesAndCutsRunsPastTheEnd) {
  std::set<std::pair<int, int>> got;
  RleForEachSet({1, 3, 2}, 3, 2, [&](int y, int x) { got.emplace(y, x); });
  EXPECT_EQ(got, (std::set<std::pair<int, int>>{{1, 0}, {2, 0}, {0, 1}}));
  got.clear();
  RleForEachSet({4, 100}, 3, 2, [&](int y, int x) { got.emplace(y, x); });
  EXPECT_EQ(got, (std::set<std::pair<int, int>>{{1, 1}, {2, 1}}));
}

}  // namespace
}  // namespace avd
