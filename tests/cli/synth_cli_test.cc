// The real avd-synth binary: a small session end to end, usage errors, no silent overwrite.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "support/test_support.h"

namespace avd {
namespace {

using nlohmann::json;
using test::Quote;
using test::RunCommand;

std::string Synth(const std::string& args) {
  return Quote(test::ToolPath("avd-synth").string()) + " " + args;
}

TEST(AvdSynth, SmallSessionWithConfigFileAndJsonSummary) {
  test::TempDir dir;
  const auto cfg = dir / "synth.json";
  std::ofstream(cfg)
      << R"({"encoder": {"preset": "ultrafast"}, "lidar": {"scan_s": 0.2}, "clips": 9})";
  const auto out = dir / "s";
  // --clips on the command line wins over the config's 9.
  const auto r = RunCommand(Synth("--out " + Quote(out.string()) +
                                  " --clips 2 --seed 3 --size 320x180 --duration-s 1 "
                                  "--range-m 3:12 --materials wood,rubber --config " +
                                  Quote(cfg.string()) + " --json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json summary = json::parse(r.out);
  EXPECT_EQ(summary["clips"], 2);
  EXPECT_GE(summary["events"].get<int>(), 2);
  std::ifstream in(out / "truth.json");
  const json truth = json::parse(in);
  ASSERT_EQ(truth["clips"].size(), 2u);
  for (const json& c : truth["clips"]) {
    EXPECT_TRUE(c["material"] == "wood" || c["material"] == "rubber");
    for (const json& e : c["events"]) {
      EXPECT_GE(e["range_m"].get<double>(), 2.5);
      EXPECT_LE(e["range_m"].get<double>(), 13.0);
    }
  }
  EXPECT_EQ(truth["generator"]["config"]["encoder"]["preset"], "ultrafast");
  EXPECT_EQ(truth["generator"]["config"]["width"], 320);
  // Running again onto the same folder without --force is refused and changes nothing.
  const auto again = RunCommand(Synth("--out " + Quote(out.string()) + " --clips 1"));
  EXPECT_EQ(again.exit_code, 2);
  EXPECT_NE(again.err.find("--force"), std::string::npos) << again.err;
}

TEST(AvdSynth, UsageErrors) {
  test::TempDir dir;
  const std::string out = " --out " + Quote((dir / "x").string());
  auto r = RunCommand(Synth("--clips 2"));
  EXPECT_EQ(r.exit_code, 2) << "--out is required";
  r = RunCommand(Synth(out + " --size 1280by720"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("WIDTHxHEIGHT"), std::string::npos) << r.err;
  r = RunCommand(Synth(out + " --materials wood,woood"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("'woood'"), std::string::npos) << r.err;
  std::ofstream(dir / "bad.json") << R"({"audio": {"codec": "mp3"}})";
  r = RunCommand(Synth(out + " --config " + Quote((dir / "bad.json").string())));
  EXPECT_EQ(r.exit_code, 2) << "a config file stands for options: its mistakes are usage errors";
  EXPECT_NE(r.err.find("audio/codec"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
  r = RunCommand(Synth("--help"));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("--range-m"), std::string::npos);
}

}  // namespace
}  // namespace avd
