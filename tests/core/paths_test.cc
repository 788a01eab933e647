#include "libavd/core/paths.h"

#include <gtest/gtest.h>

#include <fstream>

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

}  // namespace
}  // namespace avd
