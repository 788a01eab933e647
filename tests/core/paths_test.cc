#include "libavd/core/paths.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <string>
#include <vector>

#include "libavd/core/error.h"
#include "support/test_support.h"

namespace avd {
namespace {
namespace fs = std::filesystem;

TEST(ResolveInside, AcceptsPathsInTheSession) {
  test::TempDir dir;
  fs::create_directories(dir / "clips");
  const fs::path p = ResolveInside(dir.path(), "clips/./a.MOV", "clips/0/path");
  EXPECT_EQ(p, fs::weakly_canonical(dir.path()) / "clips" / "a.MOV");
  EXPECT_NO_THROW(ResolveInside(dir.path(), "clips/../lidar/x.lvx", "x"));
}

TEST(ResolveInside, RejectsEscapes) {
  test::TempDir dir;
  for (const char* bad : {"../other/a.mov", "clips/../../a.mov", "/etc/passwd", ""}) {
    try {
      ResolveInside(dir.path(), bad, "clips/3/path");
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("clips/3/path"), std::string::npos) << e.what();
    }
  }
  // A symlink inside the session that points outside it.
  fs::create_directory_symlink("/tmp", dir / "out");
  EXPECT_THROW(ResolveInside(dir.path(), "out/x.mov", "clips/0/path"), Error);
}

TEST(AtomicFile, OldContentSurvivesUntilCommit) {
  test::TempDir dir;
  const fs::path p = dir / "result.json";
  WriteFileAtomic(p, "old");
  {
    AtomicFile f(p);
    std::ofstream(f.temp_path()) << "new but unfinished";
    EXPECT_EQ(ReadFile(p), "old");
  }  // dropped without Commit()
  EXPECT_EQ(ReadFile(p), "old");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir.path()), fs::directory_iterator()), 1);
  {
    AtomicFile f(p);
    std::ofstream(f.temp_path()) << "new";
    f.Commit();
  }
  EXPECT_EQ(ReadFile(p), "new");
}

// A dead process's temporaries and stages go; a live writer's (this process) stay.
TEST(StaleFiles, OnlyThoseOfDeadProcessesAreRemoved) {
  test::TempDir dir;
  // pid 2^22+1 is above Linux's pid_max limit, so no process has it.
  const std::string dead = "4194305";
  const std::string live = std::to_string(::getpid());
  for (const std::string& n : std::vector<std::string>{
           "a.h5.tmp-" + dead + "-0", "a.h5.tmp-" + live + "-3", "a.h5", "b.tmp-x-1"}) {
    std::ofstream(dir / n) << "x";
  }
  fs::create_directories(dir / ("out.partial-" + dead));
  fs::create_directories(dir / ("out.partial-" + live));
  RemoveStaleTemps(dir.path());
  RemoveStaleStages(dir / "out");
  EXPECT_FALSE(fs::exists(dir / ("a.h5.tmp-" + dead + "-0")));
  EXPECT_FALSE(fs::exists(dir / ("out.partial-" + dead)));
  EXPECT_TRUE(fs::exists(dir / ("a.h5.tmp-" + live + "-3")));
  EXPECT_TRUE(fs::exists(dir / ("out.partial-" + live)));
  EXPECT_TRUE(fs::exists(dir / "a.h5"));
  EXPECT_TRUE(fs::exists(dir / "b.tmp-x-1"));
}

}  // namespace
}  // namespace avd
