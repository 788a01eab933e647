// ReadShardSet (core/shards.h): the shard.json files of a merge are one whole run, or an error
// that names the file or the missing shards.
#include "libavd/core/shards.h"

#include <gtest/gtest.h>

#include <string>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "support/test_support.h"

namespace avd {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const ShardSetFormat kFormat{"avd-x", "avd-x-shard", 1, "key", "other inputs", ""};

fs::path Shard(const test::TempDir& dir, const std::string& name, int k, int n,
               const std::string& key = "abc", const std::string& format = "avd-x-shard") {
  const fs::path d = dir / name;
  fs::create_directories(d);
  WriteFileAtomic(d / "shard.json",
                  json{{"format", format}, {"version", 1}, {"key", key}, {"shard", {k, n}}}.dump());
  return d;
}

std::string ErrorOf(const std::vector<fs::path>& shards) {
  try {
    ReadShardSet(shards, kFormat, "test");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(ShardSet, AWholeRunInAnyOrderEachWithItsFolder) {
  test::TempDir dir;
  const auto docs = ReadShardSet({Shard(dir, "b", 2, 2), Shard(dir, "a", 1, 2)}, kFormat, "test");
  ASSERT_EQ(docs.size(), 2u);
  EXPECT_EQ(docs[0]["shard"][0], 2);
  EXPECT_EQ(docs[0]["dir"], (dir / "b").string());
}

TEST(ShardSet, RefusesWhatIsNotOneWholeRun) {
  test::TempDir dir;
  const fs::path one = Shard(dir, "one", 1, 4), three = Shard(dir, "three", 3, 4);
  EXPECT_NE(ErrorOf({one, three}).find("missing shard(s) 2/4, 4/4"), std::string::npos);
  EXPECT_NE(ErrorOf({one, one}).find("is given twice"), std::string::npos);
  const std::string other = ErrorOf({one, Shard(dir, "other", 2, 4, "xyz")});
  EXPECT_NE(other.find("other/shard.json: belongs to another run (other inputs"), std::string::npos)
      << other;
  EXPECT_NE(ErrorOf({one, Shard(dir, "n5", 2, 5)}).find("belongs to another run"),
            std::string::npos);
  EXPECT_NE(
      ErrorOf({Shard(dir, "fmt", 1, 1, "abc", "avd-y-shard")}).find("not a shard of this avd-x"),
      std::string::npos);
  fs::create_directories(dir / "empty");
  EXPECT_NE(ErrorOf({dir / "empty"}).find("not a shard folder (no shard.json)"), std::string::npos);
  EXPECT_NE(ErrorOf({}).find("no shard folders"), std::string::npos);
}

}  // namespace
}  // namespace avd
