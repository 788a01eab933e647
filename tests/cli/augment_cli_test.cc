// avd-augment's command line: usage errors, refusals and what it prints.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "support/test_support.h"

namespace avd {
namespace {
namespace fs = std::filesystem;
using test::Quote;
using test::RunCommand;

std::string Augment(const std::string& args) {
  return Quote(test::ToolPath("avd-augment").string()) + " " + args;
}

fs::path Source() { return test::FixturePath("dataset20"); }

TEST(AugmentCli, UsageErrorsExitTwo) {
  const std::string d = Quote(Source().string());
  test::TempDir dir;
  const std::string out = Quote((dir / "a").string());
  for (const std::string& args :
       {std::string(""), "--dataset " + d + " --out " + out,  // no --count
        "--dataset " + d + " --out " + out + " --count 0",
        "--dataset " + d + " --out " + out + " --count 2 --events 1:3",
        "--dataset " + d + " --out " + out + " --count 2 --events 4:2",
        "--dataset " + d + " --out " + out + " --count 2 --store half",
        "--dataset " + d + " --out " + out + " --count 2 --feather-px -1"}) {
    const test::CommandResult r = RunCommand(Augment(args));
    EXPECT_EQ(r.exit_code, 2) << args << "\n" << r.err;
    EXPECT_FALSE(fs::exists(dir / "a")) << args;
  }
}

// A copy of the source dataset at `dst` whose split files h5py edits: `edit` runs once per split
// file `f`, or (per = "sequences") once per sequence group `g` of it.
fs::path EditedCopy(const fs::path& dst, const std::string& edit, const std::string& per) {
  fs::create_directories(dst);
  for (const char* f : {"dataset.json", "train.h5", "val.h5", "test.h5"})
    fs::copy_file(Source() / f, dst / f);
  const std::string body =
      per.empty() ? "    " + edit + "\n" : "    for g in f['" + per + "'].values(): " + edit + "\n";
  const std::string py =
      "import h5py,sys\n"
      "for s in ('train','val','test'):\n"
      "  with h5py.File(sys.argv[1]+'/'+s+'.h5','r+') as f:\n" +
      body;
  EXPECT_EQ(RunCommand("/usr/bin/python3 -c " + Quote(py) + " " + Quote(dst.string())).exit_code,
            0);
  return dst;
}

TEST(AugmentCli, RefusesAnOutputOverItsInputAndADatasetWithoutMasksOrImpacts) {
  test::TempDir dir;
  // --out the source dataset itself: refused before any work, nothing touched.
  const test::CommandResult over =
      RunCommand(Augment("--dataset " + Quote(Source().string()) + " --out " +
                         Quote(Source().string()) + " --count 2"));
  EXPECT_EQ(over.exit_code, 1);
  EXPECT_TRUE(fs::exists(Source() / "train.h5"));
  // Not a dataset.
  fs::create_directories(dir / "empty");
  const test::CommandResult none =
      RunCommand(Augment("--dataset " + Quote((dir / "empty").string()) + " --out " +
                         Quote((dir / "a").string()) + " --count 2"));
  EXPECT_EQ(none.exit_code, 1);
  EXPECT_NE(none.err.find("dataset.json"), std::string::npos) << none.err;
  // A dataset whose sequences have no masks (a real recording's): a clear error.
  const fs::path nomask = EditedCopy(dir / "nomask", "g.attrs['has_masks']=0", "sequences");
  const test::CommandResult r =
      RunCommand(Augment("--dataset " + Quote(nomask.string()) + " --out " +
                         Quote((dir / "a").string()) + " --count 2"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("masks"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "a"));
  // Sequences with masks but no impact with known times (every event's truth flag cleared):
  // nothing to paste a sound from.
  const fs::path nohit = EditedCopy(dir / "nohit",
                                    "e=f['events'][...]; e['truth']=0; "
                                    "f['events'][...]=e",
                                    "");
  const test::CommandResult h =
      RunCommand(Augment("--dataset " + Quote(nohit.string()) + " --out " +
                         Quote((dir / "b").string()) + " --count 2"));
  EXPECT_EQ(h.exit_code, 1);
  EXPECT_NE(h.err.find("truth events"), std::string::npos) << h.err;
  EXPECT_FALSE(fs::exists(dir / "b"));
}

TEST(AugmentCli, PairsOfADatasetWithEmptySplits) {
  // dataset2's two sequences are both in train: val and test hold none.
  test::TempDir dir;
  const test::CommandResult r =
      RunCommand(Augment("pairs --dataset " + Quote(test::FixturePath("dataset2").string()) +
                         " --out " + Quote((dir / "p").string()) + " --json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  EXPECT_GT(j["pairs"].get<int>(), 0);
  EXPECT_TRUE(j["counts"].contains("train"));
  EXPECT_FALSE(j["counts"].contains("val"));
}

TEST(AugmentCli, PrintsWhatItMadeAndAJsonReport) {
  test::TempDir dir;
  const test::CommandResult r =
      RunCommand(Augment("--dataset " + Quote(Source().string()) + " --out " +
                         Quote((dir / "a").string()) + " --count 3 --seed 9 --events 2:3 --json"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(r.out);
  int n = 0;
  for (const auto& [split, k] : j["sequences"].items()) n += k.get<int>();
  EXPECT_EQ(n, 3);
  for (const auto& [events, k] : j["events_histogram"].items()) {
    EXPECT_GE(std::stoi(events), 1);  // 2 or 3, less any occluded
    EXPECT_LE(std::stoi(events), 3);
  }
}

}  // namespace
}  // namespace avd
