// The real avd-synth binary: a small session end to end, usage errors, no silent overwrite.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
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

// --impacts: every event sounds like one of the recordings (the map confines a material to its
// files), truth.json names each event's file and the bank's hashes; a folder without sound files
// or a map to a file it does not hold is an error naming it, and nothing is written.
TEST(AvdSynth, RecordedImpactsFromAFolderWithAMaterialMap) {
  test::TempDir dir;
  const std::string bank = (std::filesystem::path(AVD_SOURCE_DIR) / "data" / "impacts").string();
  const auto cfg = dir / "synth.json";
  std::ofstream(cfg) << R"({"audio": {"impacts_map": {"metal": ["drum_cowbell.flac"]}},
                           "encoder": {"preset": "ultrafast"}, "lidar": {"scan_s": 0.2}})";
  const auto out = dir / "s";
  const auto r = RunCommand(Synth("--out " + Quote(out.string()) + " --impacts " + Quote(bank) +
                                  " --clips 4 --seed 5 --size 320x180 --duration-s 1 "
                                  "--materials metal,wood --config " +
                                  Quote(cfg.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(out / "truth.json");
  const json truth = json::parse(in);
  EXPECT_EQ(truth["impacts"]["source"], "recordings");
  ASSERT_EQ(truth["impacts"]["files"].size(), 10u);
  EXPECT_EQ(truth["impacts"]["files"][0]["sha256"].get<std::string>().size(), 64u);
  int events = 0;
  for (const json& c : truth["clips"]) {
    for (const json& e : c["events"]) {
      ++events;
      ASSERT_TRUE(e.contains("sound_file")) << e.dump();
      if (c["material"] == "metal") {
        EXPECT_EQ(e["sound_file"], "drum_cowbell.flac");
      }
    }
  }
  EXPECT_GE(events, 4);

  const test::TempDir empty;
  auto bad = RunCommand(Synth("--out " + Quote((dir / "b").string()) + " --impacts " +
                              Quote(empty.path().string()) + " --clips 1 --size 320x180"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find(empty.path().string()), std::string::npos) << bad.err;
  EXPECT_NE(bad.err.find("no .flac or .wav"), std::string::npos) << bad.err;
  std::ofstream(cfg) << R"({"audio": {"impacts_map": {"foam": ["missing.flac"]}}})";
  bad = RunCommand(Synth("--out " + Quote((dir / "b").string()) + " --impacts " + Quote(bank) +
                         " --clips 1 --size 320x180 --config " + Quote(cfg.string())));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_NE(bad.err.find("missing.flac"), std::string::npos) << bad.err;
  EXPECT_FALSE(std::filesystem::exists(dir / "b"));
}

// --soft-contacts reaches the session: the truth's config says so, and each contact after the
// first comes later than in the same session without it (the object stays on the ground for
// its contact duration at every bounce).
TEST(AvdSynth, SoftContactsFlagDelaysEveryLaterBounce) {
  test::TempDir dir;
  const std::string common =
      " --clips 2 --seed 8 --size 320x180 --duration-s 1.5 --materials foam,rubber";
  const auto soft = dir / "soft";
  const auto rigid = dir / "rigid";
  ASSERT_EQ(
      RunCommand(Synth("--out " + Quote(soft.string()) + common + " --soft-contacts")).exit_code,
      0);
  ASSERT_EQ(RunCommand(Synth("--out " + Quote(rigid.string()) + common)).exit_code, 0);
  std::ifstream a(soft / "truth.json"), b(rigid / "truth.json");
  const json ts = json::parse(a), tr = json::parse(b);
  EXPECT_EQ(ts["generator"]["config"]["scene"]["soft_contacts"], true);
  EXPECT_EQ(tr["generator"]["config"]["scene"]["soft_contacts"], false);
  int later = 0;
  for (size_t c = 0; c < ts["clips"].size(); ++c) {
    const json& es = ts["clips"][c]["events"];
    const json& er = tr["clips"][c]["events"];
    ASSERT_FALSE(es.empty());
    EXPECT_DOUBLE_EQ(es[0]["t_contact_s"].get<double>(), er[0]["t_contact_s"].get<double>());
    for (size_t k = 1; k < std::min(es.size(), er.size()); ++k) {
      EXPECT_GT(es[k]["t_contact_s"].get<double>(), er[k]["t_contact_s"].get<double>())
          << c << " " << k;
      ++later;
    }
  }
  EXPECT_GE(later, 1);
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
