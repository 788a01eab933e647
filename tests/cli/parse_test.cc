// Number pairs of the command line: what is accepted and what is a usage error.
#include "libavd/cli/parse.h"

#include <gtest/gtest.h>

#include "libavd/core/error.h"

namespace avd::cli {
namespace {

TEST(ParsePairs, WholeNumbersAroundOneSeparator) {
  EXPECT_EQ(ParseWholePair("1280x720", 'x', "t", "--size", "WxH"),
            (std::pair<int64_t, int64_t>{1280, 720}));
  EXPECT_EQ(ParseWholePair("2/4", '/', "t", "--shard", "K/N"), (std::pair<int64_t, int64_t>{2, 4}));
  for (const char* bad : {"1280xx720", "1e3x720", "12.5x7", "12x", "x720", " 12x7", "12x7 ",
                          "12x7x1", "", "1280by720"}) {
    try {
      ParseWholePair(bad, 'x', "avd-synth", "--size", "WxH");
      ADD_FAILURE() << "'" << bad << "' was accepted";
    } catch (const Error& e) {
      EXPECT_EQ(e.kind(), ErrorKind::kUsage) << bad;
      EXPECT_NE(std::string(e.what()).find(std::string("--size '") + bad + "': expected WxH"),
                std::string::npos)
          << e.what();
    }
  }
  EXPECT_THROW(ParseWholePair("1/2x", '/', "t", "--shard", "K/N"), Error);
}

TEST(ParsePairs, RealNumbers) {
  EXPECT_EQ(ParseRealPair("2:65", ':', "t", "--range-m", "MIN:MAX"),
            (std::pair<double, double>{2.0, 65.0}));
  EXPECT_EQ(ParseRealPair("0.5:1e2", ':', "t", "--range-m", "MIN:MAX"),
            (std::pair<double, double>{0.5, 100.0}));
  EXPECT_THROW(ParseRealPair("2::65", ':', "t", "--range-m", "MIN:MAX"), Error);
  EXPECT_THROW(ParseRealPair("2:65m", ':', "t", "--range-m", "MIN:MAX"), Error);
}

}  // namespace
}  // namespace avd::cli
