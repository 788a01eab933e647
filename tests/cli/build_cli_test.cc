// The real avd-build binary: exit codes and reports. (Kills at any moment, data-loss refusals and
// every other bad input: the corpus, tests/data/bad/cases.json.)
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "support/test_support.h"

namespace avd {
namespace {

using nlohmann::json;
using test::Quote;
using test::RunCommand;
namespace fs = std::filesystem;

fs::path Session() { return test::FixturePath("session20"); }

std::string Build(const std::string& args) {
  return Quote(test::ToolPath("avd-build").string()) + " " + args;
}

class AvdBuild : public ::testing::Test {
 protected:
  void SetUp() override {
    // Outside ctest (no AVD_FIXTURES) there is nothing to test against; under it, a missing
    // session is the fixture failing, not a reason to pass.
    if (Session().empty())
      GTEST_SKIP() << "needs the fixture_session20 CTest fixture (run through ctest)";
    ASSERT_TRUE(fs::exists(Session() / "session.json"))
        << Session() << ": the fixture made no session";
    std::ofstream(dir / "small.json") << R"({"frames": {"crop": [96, 96]}})";
  }
  test::TempDir dir;
};

TEST_F(AvdBuild, UsageAndJsonReport) {
  EXPECT_EQ(RunCommand(Build("")).exit_code, 2);
  EXPECT_EQ(RunCommand(Build("--session " + Quote(Session().string()))).exit_code, 2)
      << "--out missing";
  auto r = RunCommand(Build("--session " + Quote(Session().string()) + " --out x --shard 0/3"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("1 <= K <= N"), std::string::npos) << r.err;
  r = RunCommand(Build("--session " + Quote((dir / "nowhere").string()) + " --out " +
                       Quote((dir / "x").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a session folder"), std::string::npos) << r.err;
  r = RunCommand(Build("--session " + Quote(Session().string()) + " --out " +
                       Quote((dir / "avd").string()) + " --config " +
                       Quote((dir / "small.json").string()) + " --json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json rep = json::parse(r.out);
  EXPECT_EQ(rep["sequences"], 20);
  EXPECT_EQ(rep["train"], 16);
  r = RunCommand(
      Build("merge " + Quote((dir / "avd").string()) + " --out " + Quote((dir / "m").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a shard folder"), std::string::npos) << r.err;
}

TEST_F(AvdBuild, RejectedClipExitsWith3AndStrictWith1) {
  const fs::path s = dir / "session";
  fs::copy(Session(), s, fs::copy_options::recursive);
  std::ofstream(s / "clips" / "clip_007.mov", std::ios::binary) << "not a clip any more";
  auto r = RunCommand(Build("--session " + Quote(s.string()) + " --out " +
                            Quote((dir / "avd").string()) + " --config " +
                            Quote((dir / "small.json").string())));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.out.find("rejected: synth-seed5/clips/clip_007.mov"), std::string::npos) << r.out;
  r = RunCommand(Build("--session " + Quote(s.string()) + " --out " +
                       Quote((dir / "strict").string()) + " --strict --config " +
                       Quote((dir / "small.json").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--strict"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace avd
