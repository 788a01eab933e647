// Number pairs of the command line: what is accepted and what is a usage error.
#include "libavd/cli/parse.h"

#include <gtest/gtest.h>

#include <CLI/CLI.hpp>
#include <fstream>

#include "libavd/augment/augment.h"
#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/dataset/build.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"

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

// The flags of an options table: a flag given wins, one not given leaves the value alone, and a
// value outside the declared range is a parse error naming the flag.
TEST(TableFlags, GivenFlagsOverrideAndRangesHold) {
  auto parse = [](std::vector<std::string> args, synth::SynthOptions* s) {
    CLI::App app;
    TableFlags flags;
    flags.Add(app, synth::SynthOptionTable().Fields(), synth::SynthConfigJson(*s));
    std::reverse(args.begin(), args.end());
    app.parse(args);
    synth::SynthOptionTable().Apply(flags.Overrides(), s, "command line");
  };
  synth::SynthOptions s;
  s.clips = 9;  // as a config file would have set it
  parse({"--seed", "42", "--fps", "60", "--audio", "pcm"}, &s);
  EXPECT_EQ(s.seed, 42u);
  EXPECT_EQ(s.fps, 60);
  EXPECT_EQ(s.audio_codec, "pcm");
  EXPECT_EQ(s.clips, 9) << "a flag not given leaves the value alone";
  for (const auto& bad : std::vector<std::vector<std::string>>{
           {"--clips", "0"}, {"--clips", "2.5"}, {"--fps", "nan"}, {"--audio", "mp3"}}) {
    synth::SynthOptions t;
    EXPECT_THROW(parse(bad, &t), CLI::ValidationError) << bad[0] << " " << bad[1];
  }
}

// schemas/*-config.schema.json are what the tables declare (regenerate them with
// `avd-synth --config-schema` and `avd-build --config-schema`).
TEST(ConfigSchemas, FilesAreTheTables) {
  const auto schemas = test::DataPath("..") / ".." / "schemas";
  EXPECT_EQ(avd::json::ParseFile(schemas / "synth-config.schema.json"),
            synth::SynthOptionTable().Schema())
      << "run: avd-synth --config-schema > schemas/synth-config.schema.json";
  EXPECT_EQ(avd::json::ParseFile(schemas / "build-config.schema.json"),
            dataset::BuildOptionTable().Schema())
      << "run: avd-build --config-schema > schemas/build-config.schema.json";
  EXPECT_EQ(avd::json::ParseFile(schemas / "augment-config.schema.json"),
            augment::AugmentOptionTable().Schema())
      << "run: avd-augment --config-schema > schemas/augment-config.schema.json";
}

}  // namespace
}  // namespace avd::cli
