// The real avd-build binary: exit codes and reports. (Kills at any moment, data-loss refusals and
// every other bad input: the corpus, tests/data/bad/cases.json.)
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "libavd/dataset/reader.h"
#include "libavd/pipeline/foreground.h"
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

// A copy of the fixture session as a real recording would come: no truth (no truth.json, no
// masks files, no "truth" in the manifest).
fs::path WithoutTruth(const fs::path& s) {
  fs::copy(test::FixturePath("session20"), s, fs::copy_options::recursive);
  fs::remove_all(s / "truth");
  fs::remove(s / "truth.json");
  json m = json::parse(std::ifstream(s / "session.json"));
  m.erase("truth");
  std::ofstream(s / "session.json") << m.dump();
  return s;
}

TEST_F(AvdBuild, ARealRecordingGetsThePipelinesMasksAndEventsThatAugmentPastes) {
  // Without truth masks the build stores the pipeline's segmentation of each clip's object and
  // its collisions' estimated times (docs/dataset.md, "Masks of real recordings"); avd-augment
  // cuts and pastes them as it does truth.
  const fs::path s = WithoutTruth(dir / "real");
  std::ofstream(dir / "one.json") << R"({"split": {"train": 1, "val": 0, "test": 0}})";
  auto r = RunCommand(Build("--session " + Quote(s.string()) + " --out " +
                            Quote((dir / "avd").string()) + " --json --config " +
                            Quote((dir / "one.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json rep = json::parse(r.out);
  EXPECT_GT(rep["estimated_events"].get<int>(), 10);
  EXPECT_EQ(rep["estimated_events"], rep["events"]);
  // Against the same clips built with their truth (the dataset20 fixture).
  const dataset::SplitReader got(dir / "avd", "train");
  std::vector<dataset::EventRecord> truth;
  for (const char* split : {"train", "val", "test"}) {
    for (auto& e : dataset::SplitReader(test::FixturePath("dataset20"), split).Events())
      truth.push_back(e);
  }
  int masked = 0, near = 0, overlapping = 0;
  std::vector<double> video_ms;
  for (const dataset::EventRecord& e : got.Events()) {
    EXPECT_FALSE(e.truth);
    const json at = got.Attrs(e.sequence);
    EXPECT_EQ(at["mask_source"], "pipeline");
    EXPECT_DOUBLE_EQ(e.range_m, at["range_m"].get<double>());
    const auto t = std::min_element(truth.begin(), truth.end(), [&](const auto& a, const auto& b) {
      return (a.sequence != e.sequence) + std::abs(a.t_video_s - e.t_video_s) <
             (b.sequence != e.sequence) + std::abs(b.t_video_s - e.t_video_s);
    });
    ASSERT_EQ(t->sequence, e.sequence);
    // Estimates: the contact within a frame, the sound within a millisecond (uncalibrated: the
    // onset picker's delay stays in).
    video_ms.push_back(1e3 * std::abs(t->t_video_s - e.t_video_s));
    near += video_ms.back() < 1e3 / 240 && std::abs(t->t_audio_s - e.t_audio_s) < 1e-3;
    const auto m = got.Masks(e.sequence, e.frame_e, e.frame_e);
    if (m.empty()) continue;
    ++masked;
    const cv::Rect box = cv::boundingRect(m.begin()->second);
    overlapping += pipeline::BoxIoU(box, t->bbox) >= 0.5;
  }
  const int n = rep["events"].get<int>();
  EXPECT_EQ(masked, n) << "every event's object has its mask at I_e";
  EXPECT_GE(near, 0.9 * n) << near << " of " << n;
  std::sort(video_ms.begin(), video_ms.end());
  EXPECT_LT(video_ms[video_ms.size() / 2], 0.5);
  EXPECT_GE(overlapping, 0.9 * n) << overlapping << " of " << n;
  r = RunCommand(Quote(test::ToolPath("avd-augment").string()) + " --dataset " +
                 Quote((dir / "avd").string()) + " --out " + Quote((dir / "aug").string()) +
                 " --count 4 --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json aug = json::parse(r.out);
  EXPECT_EQ(aug["sequences"]["train"], 4);
  // Scored against the pasted objects' labels (several per sequence, matched by time), not one
  // anchor event per sequence.
  r = RunCommand(Quote(test::ToolPath("avd-eval").string()) + " run -q --dataset " +
                 Quote((dir / "aug").string()) + " --split train --report " +
                 Quote((dir / "rep").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json ev = json::parse(std::ifstream(dir / "rep" / "report.json"))["groups"][0]["events"];
  EXPECT_EQ(ev["truth"], aug["events"]);
  EXPECT_GE(ev["recall"].get<double>(), 0.8) << ev.dump();
}

TEST_F(AvdBuild, ALongRecordingWithoutTakesIsCutAroundItsSounds) {
  // A real recording of minutes that nobody marked: no takes in session.json, no truth. The
  // build cuts it into windows around its candidate sounds (the pipeline's stream planner) and
  // labels each; every window keeps the recording's PTS.
  const fs::path s = dir / "long";
  std::ofstream(dir / "lens.json") << R"({"camera": {"focal_px": 1500}})";
  auto r =
      RunCommand(Quote(test::ToolPath("avd-synth").string()) + " -q --out " + Quote(s.string()) +
                 " --clips 1 --duration-s 24 --events-per-minute 20 --anchors 1 --size "
                 "320x180 --range-m 6:10 --seed 4 --config " +
                 Quote((dir / "lens.json").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json truth = json::parse(std::ifstream(s / "truth.json"))["clips"][0];
  json m = json::parse(std::ifstream(s / "session.json"));
  ASSERT_TRUE(m["clips"][0].contains("takes"));
  m["clips"][0].erase("takes");
  m.erase("truth");
  std::ofstream(s / "session.json") << m.dump(1);
  std::ofstream(dir / "cut.json")
      << R"({"frames": {"crop": [0, 0]}, "split": {"train": 1, "val": 0, "test": 0}})";
  r = RunCommand(Build("--session " + Quote(s.string()) + " --out " +
                       Quote((dir / "avd").string()) + " --json --config " +
                       Quote((dir / "cut.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json rep = json::parse(r.out);
  const int throws = static_cast<int>(truth["takes"].size());  // 7: one every 3 s
  EXPECT_GE(rep["sequences"].get<int>(), throws - 1);
  EXPECT_LE(rep["sequences"].get<int>(), 3 * throws);
  const dataset::SplitReader got(dir / "avd", "train");
  double last_s = -1;
  std::vector<std::pair<double, double>> spans;
  for (size_t k = 0; k < got.ids().size(); ++k) {
    const std::string& id = got.ids()[k];
    EXPECT_NE(id.find(".clip_000.w"), std::string::npos) << id;
    const std::vector<double> pts = got.Pts(id);
    ASSERT_GE(pts.size(), 2u);
    EXPECT_GT(pts.front(), last_s) << id << ": windows in order, sharing no frame";
    last_s = pts.back();
    spans.emplace_back(pts.front(), pts.back());
    const json at = got.Attrs(id);
    EXPECT_NEAR(at["audio_t0_s"].get<double>(), pts.front(), 1.0 / 48000 + 1e-9);
  }
  // Every throw's first contact lies in a window (its sound was a candidate), and the labeller's
  // events lie near true contacts.
  int covered = 0;
  for (const json& t : truth["takes"]) {
    double first = 1e9;
    for (const json& e : truth["events"])
      if (e["take"] == t["index"]) first = std::min(first, e["t_contact_s"].get<double>());
    for (const auto& [a, b] : spans) covered += first >= a && first <= b;
  }
  EXPECT_GE(covered, throws - 1);
  int near = 0;
  for (const dataset::EventRecord& e : got.Events()) {
    for (const json& t : truth["events"])
      near += std::abs(t["t_contact_s"].get<double>() - e.t_video_s) < 1.0 / 240;
  }
  EXPECT_GE(near, throws / 2) << got.Events().size() << " events";
}

}  // namespace
}  // namespace avd
