// avd-build on a synthetic session with known truth (acceptance of the avd-build issue).
#include "libavd/dataset/build.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <set>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/manifest.h"
#include "libavd/dataset/split.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"

namespace avd::dataset {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

json Load(const fs::path& p) { return json::parse(ReadFile(p)); }

class BuildTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    // CTest makes the session once for all the tests (fixture_session20); run by hand, the
    // binary makes its own with the same settings.
    if (const fs::path shared = test::FixturePath("session20");
        !shared.empty() && fs::exists(shared / "session.json")) {
      session_ = shared;
      return;
    }
    session_ = dir_->path() / "session";
    synth::SynthOptions o;
    o.out_dir = dir_->path() / "session";
    o.clips = 20;
    o.seed = 5;
    o.width = 320;
    o.height = 180;
    o.duration_s = 1.0;
    o.preset = "ultrafast";
    o.lidar_scan_s = 2.0;
    o.progress = false;
    synth::GenerateSession(o);
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path Session() { return session_; }
  static BuildOptions Options(const fs::path& out) {
    BuildOptions b;
    b.sessions = {Session()};
    b.out = out;
    b.progress = false;
    // A small crop keeps the tests fast; the default (224 px) is what the benchmark measures.
    b.frames.crop_width = 96;
    b.frames.crop_height = 96;
    return b;
  }
  static test::TempDir* dir_;
  static fs::path session_;
};
test::TempDir* BuildTest::dir_ = nullptr;
fs::path BuildTest::session_;

TEST_F(BuildTest, SplitsTruthAndH5pyReadsEverything) {
  test::TempDir out;
  const BuildReport r = Build(Options(out / "avd"));
  EXPECT_TRUE(r.rejected.empty()) << r.ToJson().dump();
  EXPECT_EQ(r.sequences, 20);
  EXPECT_EQ(r.train, 16);
  EXPECT_EQ(r.val, 2);
  EXPECT_EQ(r.test, 2);
  const auto py = test::RunCommand(
      "/usr/bin/python3 " +
      test::Quote(std::string(AVD_SOURCE_DIR) + "/tests/dataset/check_dataset.py") + " " +
      test::Quote((out / "avd").string()));
  ASSERT_EQ(py.exit_code, 0) << py.out << py.err;
  const json got = json::parse(py.out);
  ASSERT_EQ(got["sequences"].size(), 20u);
  const json truth = Load(Session() / "truth.json");
  std::map<std::string, double> anchor_range;
  for (const json& a : truth["anchors"]) anchor_range[a["id"]] = a["range_m"];
  std::map<std::string, std::string> clip_anchor;
  for (const json& c : truth["clips"]) clip_anchor[c["id"]] = c["anchor"];
  double worst_sigmas = 0;
  for (const auto& [id, s] : got["sequences"].items()) {
    const double truth_range = anchor_range[clip_anchor[s["clip"].get<std::string>()]];
    const double err = std::abs(s["range_m"].get<double>() - truth_range);
    const double sigma = s["range_sigma_m"].get<double>();
    EXPECT_LE(err, 4 * sigma + 0.002)
        << id << ": " << s["range_m"] << " vs " << truth_range << " (sigma " << sigma << ")";
    worst_sigmas = std::max(worst_sigmas, err / sigma);
    EXPECT_EQ(s["frames"], 240);
    EXPECT_EQ(s["audio_rate"], 48000);
    EXPECT_NEAR(s["audio_seconds"].get<double>(), 1.0, 1e-6);
    EXPECT_EQ(s["masks"], 1);
    EXPECT_FALSE(s["zed_depth_m"].is_null()) << id;
    // Stored RGB: these 320x180 frames are kept whole (smaller than the crop), and the scene's
    // orange-and-white boards (BGR 30,120,240), earth and grass make red outweigh blue (about
    // 182 against 104); swapped channels would show the opposite.
    const json& ch = s["mean_first_frame_channels"];
    EXPECT_GT(ch[0].get<double>(), ch[2].get<double>() + 20) << id << ": channels " << ch;
  }
  RecordProperty("worst_range_error_sigmas", std::to_string(worst_sigmas));
  // The card: counts, sources, and nothing rejected.
  const json card = Load(out / "avd" / "dataset.json");
  EXPECT_EQ(card["splits"]["train"]["sequences"], 16);
  EXPECT_TRUE(card["rejected"].empty());
  int clip_sources = 0;
  for (const json& src : card["sources"]) {
    EXPECT_EQ(src["sha256"].get<std::string>().size(), 64u);
    const std::string path = src["path"];
    for (const char* name : {"session.json", "truth.json"}) {
      if (path.ends_with(std::string("/") + name)) {
        EXPECT_EQ(src["sha256"], Sha256File(Session() / name)) << path;
      }
    }
    clip_sources += src["path"].get<std::string>().find("/clips/") != std::string::npos;
  }
  EXPECT_EQ(clip_sources, 20);
  int counted = 0;
  for (const auto& [split, mats] : card["counts"].items()) {
    for (const auto& [mat, bins] : mats.items()) {
      for (const auto& [bin, n] : bins.items()) counted += n.get<int>();
    }
  }
  EXPECT_EQ(counted, 20);
  // Truth events came along, every one of each train clip's.
  std::map<std::string, int> clip_events;
  for (const json& c : truth["clips"]) clip_events[c["id"]] = static_cast<int>(c["events"].size());
  int train_events = 0;
  for (const auto& [id, s] : got["sequences"].items()) {
    if (s["split"] == "train") train_events += clip_events[s["clip"].get<std::string>()];
  }
  EXPECT_GE(train_events, 16);
  EXPECT_EQ(card["splits"]["train"]["events"].get<int>(), train_events);
}

TEST_F(BuildTest, RerunReusesEveryClipAndWritesIdenticalFiles) {
  test::TempDir out;
  BuildOptions o = Options(out / "avd");
  Build(o);
  std::map<std::string, std::string> before;
  for (const char* f : {"train.h5", "val.h5", "test.h5", "dataset.json"})
    before[f] = ReadFile(out / "avd" / f);
  const BuildReport again = Build(o);
  EXPECT_EQ(again.reused, 20);
  for (const auto& [f, bytes] : before)
    EXPECT_TRUE(ReadFile(out / "avd" / f) == bytes) << f << " differs";
}

TEST_F(BuildTest, ShardsMergeIntoTheSameBytes) {
  test::TempDir out;
  BuildOptions whole = Options(out / "whole");
  Build(whole);
  std::vector<fs::path> shards;
  for (int k = 1; k <= 3; ++k) {
    BuildOptions s = Options(out / StrCat("part", k));
    s.shard_index = k;
    s.shard_count = 3;
    const BuildReport r = Build(s);
    EXPECT_TRUE(r.shard);
    shards.push_back(out / StrCat("part", k));
  }
  EXPECT_THROW(MergeShards({shards[0], shards[1]}, out / "merged", false), Error)
      << "a missing shard is an error";
  MergeShards(shards, out / "merged", false);
  for (const char* f : {"train.h5", "val.h5", "test.h5", "dataset.json"}) {
    EXPECT_TRUE(ReadFile(out / "merged" / f) == ReadFile(out / "whole" / f))
        << f << " differs after merge";
  }
}

TEST_F(BuildTest, SplitByObjectKeepsEachObjectInOneSplit) {
  test::TempDir out;
  BuildOptions o = Options(out / "avd");
  o.split.by = SplitBy::kObject;
  Build(o);
  const json card = Load(out / "avd" / "dataset.json");
  std::map<std::string, std::set<std::string>> splits_of;
  for (const json& s : card["sequences"]) splits_of[s["object"]].insert(s["split"]);
  EXPECT_GT(splits_of.size(), 3u);
  for (const auto& [obj, splits] : splits_of) EXPECT_EQ(splits.size(), 1u) << obj;
}

class BrokenSession : public BuildTest {
 protected:
  // A copy of the session whose manifest or clips the test changes.
  fs::path Copy(const test::TempDir& where) {
    const fs::path dst = where / "copy";
    fs::copy(Session(), dst, fs::copy_options::recursive);
    return dst;
  }
  static void EditManifest(const fs::path& dir, const std::function<void(json&)>& edit) {
    json m = Load(dir / "session.json");
    edit(m);
    std::ofstream(dir / "session.json") << m.dump(2);
  }
};

TEST_F(BrokenSession, ManifestErrorsNameTheJsonPath) {
  test::TempDir where;
  const fs::path s = Copy(where);
  EditManifest(s, [](json& m) { m["clips"][3]["material"] = "woood"; });
  try {
    LoadSession(s);
    FAIL();
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("session.json"), std::string::npos) << what;
    EXPECT_NE(
        what.find(
            "clips/3/material: 'woood' is not one of wood, metal, foam, rubber, plastic, paper"),
        std::string::npos)
        << what;
  }
  EditManifest(s, [](json& m) {
    m["clips"][3]["material"] = "wood";
    m["clips"][0]["path"] = "../../etc/passwd";
  });
  try {
    LoadSession(s);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("clips/0/path: '../../etc/passwd' escapes"),
              std::string::npos)
        << e.what();
  }
  EditManifest(s, [](json& m) {
    m["clips"][0]["path"] = "clips/clip_000.mov";
    m["clips"][1]["frobnicate"] = 1;
  });
  try {
    LoadSession(s);
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("clips/1: unknown key 'frobnicate'"), std::string::npos)
        << e.what();
  }
}

TEST_F(BrokenSession, OneBadClipIsRejectedAndTheBuildGoesOnUnlessStrict) {
  test::TempDir where;
  const fs::path s = Copy(where);
  const std::string bytes = ReadFile(s / "clips" / "clip_004.mov");
  std::ofstream(s / "clips" / "clip_004.mov", std::ios::binary)
      << bytes.substr(0, bytes.size() / 3);
  BuildOptions o = Options(where / "avd");
  o.sessions = {s};
  const BuildReport r = Build(o);
  ASSERT_EQ(r.rejected.size(), 1u);
  EXPECT_EQ(r.rejected[0].clip, "clip_004");
  EXPECT_NE(r.rejected[0].reason.find("truncated"), std::string::npos) << r.rejected[0].reason;
  EXPECT_EQ(r.ExitCode(), 3);
  EXPECT_EQ(r.sequences, 19);
  const json card = Load(where / "avd" / "dataset.json");
  ASSERT_EQ(card["rejected"].size(), 1u);
  EXPECT_EQ(card["rejected"][0]["path"], "synth-seed5/clips/clip_004.mov");
  o.strict = true;
  o.out = where / "strict";
  EXPECT_THROW(Build(o), Error);
  EXPECT_FALSE(fs::exists(where / "strict" / "dataset.json"));
}

TEST(Split, RatiosStrataAndDeterminism) {
  std::vector<SplitUnit> units;
  const char* mats[] = {"wood", "metal", "foam"};
  const char* bins[] = {"close", "mid", "far"};
  for (int i = 0; i < 90; ++i)
    units.push_back(
        {StrCat("s", i), StrCat("o", i % 9), StrCat(mats[i % 3], "/", bins[(i / 3) % 3])});
  SplitOptions o;
  const auto a = AssignSplits(units, o);
  EXPECT_EQ(AssignSplits(units, o), a);
  std::map<Split, int> n;
  std::map<std::string, std::map<Split, int>> per_stratum;
  for (size_t i = 0; i < units.size(); ++i) {
    ++n[a[i]];
    ++per_stratum[units[i].stratum][a[i]];
  }
  EXPECT_EQ(n[Split::kTrain], 72);
  EXPECT_EQ(n[Split::kVal], 9);
  EXPECT_EQ(n[Split::kTest], 9);
  for (const auto& [stratum, counts] : per_stratum) {
    EXPECT_GE(counts.at(Split::kTrain), 7) << stratum;  // 10 per stratum: 8 +- 1 in train
    EXPECT_LE(counts.at(Split::kTrain), 9) << stratum;
  }
  o.seed = 1;
  EXPECT_NE(AssignSplits(units, o), a) << "another seed, another split";
}

}  // namespace
}  // namespace avd::dataset
