// The real avd-build binary: exit codes, and a build killed at any moment leaves the previous
// dataset byte for byte as it was.
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <thread>

#include "libavd/core/hash.h"
#include "support/test_support.h"

extern char** environ;

namespace avd {
namespace {

using nlohmann::json;
using test::Quote;
using test::RunCommand;
namespace fs = std::filesystem;

fs::path Session() {
  return test::FixturePath("session20");
}

std::string Build(const std::string& args) { return Quote(test::ToolPath("avd-build").string()) + " " + args; }

std::map<std::string, std::string> Hashes(const fs::path& dir) {
  std::map<std::string, std::string> h;
  for (const auto& e : fs::directory_iterator(dir)) h[e.path().filename().string()] = Sha256File(e.path());
  return h;
}

class AvdBuild : public ::testing::Test {
 protected:
  void SetUp() override {
    // Outside ctest (no AVD_FIXTURES) there is nothing to test against; under it, a missing
    // session is the fixture failing, not a reason to pass.
    if (Session().empty()) GTEST_SKIP() << "needs the fixture_session20 CTest fixture (run through ctest)";
    ASSERT_TRUE(fs::exists(Session() / "session.json")) << Session() << ": the fixture made no session";
    std::ofstream(dir / "small.json") << R"({"frames": {"crop": [96, 96]}})";
    std::ofstream(dir / "other.json") << R"({"frames": {"crop": [160, 160]}, "seed": 3})";
  }
  test::TempDir dir;
};

TEST_F(AvdBuild, UsageAndJsonReport) {
  EXPECT_EQ(RunCommand(Build("")).exit_code, 2);
  EXPECT_EQ(RunCommand(Build("--session " + Quote(Session().string()))).exit_code, 2) << "--out missing";
  auto r = RunCommand(Build("--session " + Quote(Session().string()) + " --out x --shard 0/3"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("1 <= K <= N"), std::string::npos) << r.err;
  r = RunCommand(Build("--session " + Quote((dir / "nowhere").string()) + " --out " + Quote((dir / "x").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a session folder"), std::string::npos) << r.err;
  r = RunCommand(Build("--session " + Quote(Session().string()) + " --out " + Quote((dir / "avd").string()) + " --config " +
                       Quote((dir / "small.json").string()) + " --json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json rep = json::parse(r.out);
  EXPECT_EQ(rep["sequences"], 20);
  EXPECT_EQ(rep["train"], 16);
  r = RunCommand(Build("merge " + Quote((dir / "avd").string()) + " --out " + Quote((dir / "m").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a shard folder"), std::string::npos) << r.err;
}

TEST_F(AvdBuild, RejectedClipExitsWith3AndStrictWith1) {
  const fs::path s = dir / "session";
  fs::copy(Session(), s, fs::copy_options::recursive);
  std::ofstream(s / "clips" / "clip_007.mov", std::ios::binary) << "not a clip any more";
  auto r = RunCommand(Build("--session " + Quote(s.string()) + " --out " + Quote((dir / "avd").string()) + " --config " +
                            Quote((dir / "small.json").string())));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_NE(r.out.find("rejected: synth-seed5/clips/clip_007.mov"), std::string::npos) << r.out;
  r = RunCommand(Build("--session " + Quote(s.string()) + " --out " + Quote((dir / "strict").string()) + " --strict --config " +
                       Quote((dir / "small.json").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("--strict"), std::string::npos) << r.err;
}

TEST_F(AvdBuild, KilledMidwayLeavesThePreviousDatasetIntact) {
  const fs::path out = dir / "avd";
  auto r = RunCommand(Build("--session " + Quote(Session().string()) + " --out " + Quote(out.string()) + " --config " +
                            Quote((dir / "small.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto before = Hashes(out);
  const std::string tool = test::ToolPath("avd-build").string();
  const std::string session = Session().string(), out_s = out.string(), cfg = (dir / "other.json").string();
  int killed_midway = 0;
  for (int delay_ms : {50, 250, 600, 1000, 1500}) {
    // A different config: the build decodes every clip again and writes a different dataset.
    const char* argv[] = {tool.c_str(), "--session", session.c_str(), "--out", out_s.c_str(), "--config", cfg.c_str(),
                          "--no-cache", "-q", nullptr};
    pid_t pid = 0;
    ASSERT_EQ(posix_spawn(&pid, tool.c_str(), nullptr, nullptr, const_cast<char**>(argv), environ), 0);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
    int status = 0;
    if (waitpid(pid, &status, WNOHANG) == pid) break;  // it finished first: later delays would too
    ::kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    ++killed_midway;
    EXPECT_EQ(Hashes(out), before) << "killed after " << delay_ms << " ms";
  }
  EXPECT_GE(killed_midway, 2);
  // The next run completes it and leaves no staging behind.
  r = RunCommand(Build("--session " + Quote(Session().string()) + " --out " + Quote(out.string()) + " --config " +
                       Quote(cfg)));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(Hashes(out), before);
  for (const auto& e : fs::directory_iterator(dir.path())) {
    EXPECT_EQ(e.path().filename().string().find(".partial-"), std::string::npos) << e.path();
  }
}

}  // namespace
}  // namespace avd
