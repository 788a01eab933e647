// avd-eval end to end on the fixture dataset (built from the synthetic fixture session by the
// real avd-build): calibrate, run, score (incl. rejected predictions), clip.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "libavd/core/air.h"
#include "libavd/core/paths.h"
#include "libavd/media/video_reader.h"
#include "libavd/pipeline/depth.h"
#include "support/test_support.h"

namespace avd {
namespace {

using nlohmann::json;
using test::Quote;
using test::RunCommand;
namespace fs = std::filesystem;

std::string Eval(const std::string& args) {
  return Quote(test::ToolPath("avd-eval").string()) + " " + args;
}

class AvdEval : public ::testing::Test {
 protected:
  void SetUp() override {
    dataset = test::FixturePath("dataset20");
    if (dataset.empty())
      GTEST_SKIP() << "needs the fixture_dataset20 CTest fixture (run through ctest)";
    ASSERT_TRUE(fs::exists(dataset / "dataset.json")) << dataset << ": the fixture made no dataset";
  }
  fs::path dataset;
  test::TempDir dir;
};

TEST_F(AvdEval, Usage) {
  EXPECT_EQ(RunCommand(Eval("")).exit_code, 2);
  EXPECT_EQ(RunCommand(Eval("run --dataset x")).exit_code, 2) << "--report missing";
  auto r = RunCommand(Eval("run --dataset " + Quote(dataset.string()) +
                           " --interp spline --report " + Quote((dir / "o").string())));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("spline"), std::string::npos) << r.err;
  r = RunCommand(Eval("--version"));
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_NE(r.out.find("avd-eval"), std::string::npos);
  // A readable predictions file, so that the error can only be the missing dataset.
  const fs::path preds = dir / "one.jsonl";
  std::ofstream(preds) << R"({"sequence": "a.clip_000", "range_m": 5.0})"
                       << "\n";
  r = RunCommand(Eval("score --dataset " + Quote((dir / "nowhere").string()) + " --predictions " +
                      Quote(preds.string()) + " --report " + Quote((dir / "y").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("nowhere"), std::string::npos) << r.err;
}

TEST_F(AvdEval, CalibrateRunAndScore) {
  const fs::path calib = dir / "calib.json";
  auto r = RunCommand(Eval("-q calibrate --dataset " + Quote(dataset.string()) +
                           " --split train --out " + Quote(calib.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json c = json::parse(ReadFile(calib));
  EXPECT_EQ(c["format"], "avd-calibration");
  // The fixture session's device offset lies in avd-synth's default range [20, 60] ms.
  EXPECT_GT(c["t_hw_s"].get<double>(), 0.019);
  EXPECT_LT(c["t_hw_s"].get<double>(), 0.061);

  const fs::path out = dir / "out";
  r = RunCommand(Eval("-q run --dataset " + Quote(dataset.string()) +
                      " --split test --calibration " + Quote(calib.string()) +
                      " --fps 60,240 --interp flow,none --report " + Quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"report.json", "report.md", "events.csv", "predictions.jsonl"})
    EXPECT_TRUE(fs::exists(out / f)) << f;
  const json rep = json::parse(ReadFile(out / "report.json"));
  int groups = 0;
  for (const json& g : rep["groups"]) groups += g["method"] == "fbdepth";
  EXPECT_EQ(groups, 4);  // 2 fps x 2 interps
  EXPECT_NE(ReadFile(out / "report.md").find("Table III"), std::string::npos);

  // Scoring our own predictions again gives the same report.
  const fs::path again = dir / "again";
  r = RunCommand(Eval("-q score --dataset " + Quote(dataset.string()) +
                      " --split test --predictions " + Quote((out / "predictions.jsonl").string()) +
                      " --report " + Quote(again.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(json::parse(ReadFile(again / "report.json"))["groups"], rep["groups"]);

  // A predictions file that breaks the schema: rejected with its line, the report left alone.
  const std::string lines = ReadFile(out / "predictions.jsonl");
  const size_t first = lines.find('\n');
  ASSERT_NE(first, std::string::npos);
  WriteFileAtomic(dir / "bad.jsonl",
                  lines.substr(0, first + 1) + R"({"sequence": "x", "range_m": -}")" + "\n");
  r = RunCommand(Eval("score --dataset " + Quote(dataset.string()) +
                      " --split test --predictions " + Quote((dir / "bad.jsonl").string()) +
                      " --report " + Quote(again.string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.jsonl: line 2"), std::string::npos) << r.err;
  WriteFileAtomic(dir / "bad2.jsonl", lines.substr(0, first + 1) + lines.substr(0, first + 1) +
                                          R"({"sequence": 3, "range_m": 1})" + "\n");
  r = RunCommand(Eval("score --dataset " + Quote(dataset.string()) +
                      " --split test --predictions " + Quote((dir / "bad2.jsonl").string()) +
                      " --report " + Quote(again.string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("line 3: sequence"), std::string::npos) << r.err;
  EXPECT_EQ(json::parse(ReadFile(again / "report.json"))["groups"], rep["groups"]);
}

TEST_F(AvdEval, RunOneSequenceWithItsNotes) {
  // --sequence runs and scores only that sequence; notes.jsonl has one line per sequence × fps ×
  // method × interp with what the pipeline noted; an id the split lacks is a usage error.
  const json card = json::parse(ReadFile(dataset / "dataset.json"));
  std::string id;
  int events = 0;
  for (const json& s : card["sequences"]) {
    if (s["split"] == "test") {
      id = s["id"].get<std::string>();
      events = s["events"].get<int>();
    }
  }
  ASSERT_FALSE(id.empty());
  const fs::path out = dir / "one";
  auto r = RunCommand(Eval("-q run --dataset " + Quote(dataset.string()) +
                           " --split test --fps 60,240 --sequence " + Quote(id) + " --sequence " +
                           Quote(id) + " --report " + Quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream notes(out / "notes.jsonl");
  int lines = 0;
  for (std::string line; std::getline(notes, line); ++lines) {
    const json n = json::parse(line);
    EXPECT_EQ(n["sequence"], id);
    EXPECT_EQ(n["method"], "fbdepth");
    EXPECT_EQ(n["interp"], "flow");
    EXPECT_TRUE(n["notes"].is_array());
  }
  EXPECT_EQ(lines, 2);  // 60 and 240 fps, the id given twice run once
  std::ifstream preds(out / "predictions.jsonl");
  for (std::string line; std::getline(preds, line);) EXPECT_EQ(json::parse(line)["sequence"], id);
  const json rep = json::parse(ReadFile(out / "report.json"));
  for (const json& g : rep["groups"]) {
    if (g["method"] == "fbdepth") {
      EXPECT_EQ(g["events"]["truth"].get<int>(), events) << id;
    }
  }
  r = RunCommand(Eval("-q run --dataset " + Quote(dataset.string()) +
                      " --split test --sequence nosuch.clip --report " +
                      Quote((dir / "two").string())));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("nosuch.clip"), std::string::npos) << r.err;
}

// avd-eval run --shard K/N + avd-eval merge (issue 15): the shards' predictions joined in the
// unsharded run's order give its report, byte for byte but for the timing; a partial set, a shard
// of another run and a shard given twice are refused.
TEST_F(AvdEval, ShardsMergeIntoTheUnshardedReport) {
  const std::string run = "-q run --dataset " + Quote(dataset.string()) +
                          " --split train --fps 60,240 --interp flow,none --report ";
  auto r = RunCommand(Eval(run + Quote((dir / "whole").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string parts;
  for (int k = 1; k <= 3; ++k) {
    const fs::path p = dir / ("part" + std::to_string(k));
    r = RunCommand(Eval(run + Quote(p.string()) + " --shard " + std::to_string(k) + "/3"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(p / "shard.json")) << p;
    EXPECT_FALSE(fs::exists(p / "report.json")) << "a shard is not scored";
    parts += " " + Quote(p.string());
  }
  // Given out of order: the merge restores the split's.
  r = RunCommand(Eval("-q merge " + Quote((dir / "part3").string()) + " " +
                      Quote((dir / "part1").string()) + " " + Quote((dir / "part2").string()) +
                      " --report " + Quote((dir / "merged").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const char* f : {"predictions.jsonl", "notes.jsonl", "events.csv", "report.md"}) {
    EXPECT_EQ(ReadFile(dir / "merged" / f), ReadFile(dir / "whole" / f)) << f;
  }
  EXPECT_GT(ReadFile(dir / "whole" / "predictions.jsonl").size(), 100u);
  json a = json::parse(ReadFile(dir / "whole" / "report.json"));
  json b = json::parse(ReadFile(dir / "merged" / "report.json"));
  EXPECT_EQ(a["timing"]["sequences"], b["timing"]["sequences"]);
  EXPECT_EQ(a["timing"]["frames"], b["timing"]["frames"]);
  a.erase("timing");
  b.erase("timing");
  EXPECT_EQ(a, b);

  r = RunCommand(Eval("-q merge " + Quote((dir / "part1").string()) + " " +
                      Quote((dir / "part3").string()) + " --report " +
                      Quote((dir / "partial").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing shard(s) 2/3"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "partial"));
  r = RunCommand(Eval("-q merge " + Quote((dir / "part1").string()) + parts + " --report " +
                      Quote((dir / "twice").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("given twice"), std::string::npos) << r.err;
  r = RunCommand(Eval("-q run --dataset " + Quote(dataset.string()) +
                      " --split train --fps 240 --report " + Quote((dir / "other").string()) +
                      " --shard 2/3"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunCommand(Eval("-q merge " + Quote((dir / "part1").string()) + " " +
                      Quote((dir / "other").string()) + " " + Quote((dir / "part3").string()) +
                      " --report " + Quote((dir / "mixed").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("another run"), std::string::npos) << r.err;
  r = RunCommand(Eval(run + Quote((dir / "bad").string()) + " --shard 4/3"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("--shard '4/3'"), std::string::npos) << r.err;
}

// avd-eval calibrate --shard K/N + calibrate merge (issue 15): the shards' uncalibrated events
// joined give the unsharded calib.json byte for byte; run shards are not calibration shards.
TEST_F(AvdEval, CalibrateShardsMergeIntoTheUnshardedCalibration) {
  const std::string cal = "-q calibrate --dataset " + Quote(dataset.string()) + " --out ";
  auto r = RunCommand(Eval(cal + Quote((dir / "whole.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::string parts;
  for (int k = 1; k <= 2; ++k) {
    const fs::path p = dir / ("cal" + std::to_string(k));
    r = RunCommand(Eval(cal + Quote(p.string()) + " --shard " + std::to_string(k) + "/2"));
    ASSERT_EQ(r.exit_code, 0) << r.err;
    EXPECT_TRUE(fs::exists(p / "shard.json")) << p;
    parts = " " + Quote(p.string()) + parts;  // given last first
  }
  r = RunCommand(
      Eval("-q calibrate merge" + parts + " --out " + Quote((dir / "merged.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string whole = ReadFile(dir / "whole.json");
  EXPECT_EQ(ReadFile(dir / "merged.json"), whole);
  EXPECT_GE(json::parse(whole)["events"].get<int>(), 2) << whole;
  r = RunCommand(Eval("-q calibrate merge " + Quote((dir / "cal2").string()) + " --out " +
                      Quote((dir / "partial.json").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("missing shard(s) 1/2"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "partial.json"));
  // A calibration shard is not a run shard, nor the other way round.
  r = RunCommand(Eval("-q merge" + parts + " --report " + Quote((dir / "report").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a shard of this avd-eval run"), std::string::npos) << r.err;
  r = RunCommand(Eval("-q calibrate --out " + Quote((dir / "x.json").string())));
  EXPECT_EQ(r.exit_code, 2) << "--dataset missing";
  EXPECT_NE(r.err.find("--dataset"), std::string::npos) << r.err;
}

// avd-eval clip --drift-ppm (issue 17): each event's offset is t_hw + drift (t_video - 0) (the
// clip's start is t_ref) and its range the one those times and that offset give.
TEST_F(AvdEval, ClipDriftAddsToEachEventsOffset) {
  const fs::path session = test::FixturePath("session20");
  const json truth = json::parse(ReadFile(session / "truth.json"))["clips"][0];
  const fs::path clip = session / truth["file"].get<std::string>();
  const double t_hw = truth["t_hw_s"].get<double>(), temp = truth["temperature_c"].get<double>();
  const std::string base = Eval("clip " + Quote(clip.string()) + " --json --t-hw-s " +
                                test::Num(t_hw) + " --temperature-c " + test::Num(temp));
  auto r = RunCommand(base + " --drift-ppm 500");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json drift = json::parse(r.out)["events"];
  r = RunCommand(base);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json plain = json::parse(r.out)["events"];
  ASSERT_GE(drift.size(), 1u);
  for (const json& e : drift) {
    const double tv = e["t_video_s"], ta = e["t_audio_s"];
    EXPECT_NEAR(e["t_hw_s"].get<double>(), t_hw + 500e-6 * tv, 1e-12);
    EXPECT_NEAR(e["range_m"].get<double>(),
                pipeline::RangeFromTimes(tv, ta, t_hw + 500e-6 * tv, temp), 1e-9);
  }
  for (const json& e : plain) EXPECT_NEAR(e["t_hw_s"].get<double>(), t_hw, 1e-12);
  EXPECT_EQ(RunCommand(base + " --drift-ppm 2000").exit_code, 2) << "beyond +-1000 ppm";
}

// clip --stream on: the clip through windows around its sounds, said in "stream"; and calibrate
// --clip-events on a recording's own events (here written by hand: 30 ppm from 40 ms).
TEST_F(AvdEval, ClipStreamsAndCalibratesOnItsOwnEvents) {
  const fs::path session = test::FixturePath("session20");
  const json truth = json::parse(ReadFile(session / "truth.json"))["clips"][0];
  const fs::path clip = session / truth["file"].get<std::string>();
  auto r = RunCommand(Eval("clip " + Quote(clip.string()) + " --json --stream on --t-hw-s " +
                           test::Num(truth["t_hw_s"].get<double>())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_TRUE(j.contains("stream")) << r.out;
  EXPECT_GE(j["stream"]["windows"].get<int>(), 1);
  EXPECT_EQ(j["frames"], truth["frames"]);
  EXPECT_LE(j["stream"]["frames_decoded"].get<int>(), truth["frames"].get<int>());
  EXPECT_FALSE(json::parse(RunCommand(Eval("clip " + Quote(clip.string()) + " --json")).out)
                   .contains("stream"))
      << "a 2 s clip is read whole by default";
  EXPECT_EQ(RunCommand(Eval("clip " + Quote(clip.string()) + " --stream on --strip " +
                            Quote((dir / "strips").string())))
                .exit_code,
            2);

  json events = json::array(), known = json::array();
  for (int k = 0; k < 6; ++k) {
    const double t = 50.0 + 100 * k, range = 10 + k;
    const double ta = t + range * (1 / SpeedOfSound(20) - 1 / kSpeedOfLight_m_s) + 0.04 + 30e-6 * t;
    events.push_back({{"t_video_s", t}, {"t_audio_s", ta}, {"range_m", 0}, {"bbox", {1, 2, 3, 4}}});
    known.push_back({{"t_video_s", t}, {"range_m", range}});
  }
  WriteFileAtomic(dir / "ev.json", json({{"events", events}, {"temperature_c", 20}}).dump());
  WriteFileAtomic(dir / "known.json", json({{"events", known}}).dump());
  const std::string cal = "calibrate --clip-events " + Quote((dir / "ev.json").string());
  r = RunCommand(Eval(cal + " --known " + Quote((dir / "known.json").string()) + " --out " +
                      Quote((dir / "c.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json c = json::parse(ReadFile(dir / "c.json"));
  EXPECT_NEAR(c["drift_ppm"].get<double>(), 30, 1e-6);
  EXPECT_NEAR(c["t_hw_s"].get<double>(), 0.04 + 30e-6 * c["t_ref_s"].get<double>(), 1e-9);
  EXPECT_EQ(c["drift"]["recording"]["mode"], "known");
  EXPECT_EQ(RunCommand(Eval(cal + " --out " + Quote((dir / "d.json").string()))).exit_code, 2)
      << "neither --known nor --self";
  WriteFileAtomic(dir / "bad.json", R"({"events": [{"t_video_s": 1}]})");
  r = RunCommand(Eval(cal + " --known " + Quote((dir / "bad.json").string()) + " --out " +
                      Quote((dir / "d.json").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json: /events/0/range_m"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(dir / "d.json"));
}

// calibrate --fit-drift on clips of seconds: no drift can be told from their offsets' scatter,
// so none is fitted (the reason said), and t_hw is the plain calibration's.
TEST_F(AvdEval, CalibrateFitsNoDriftFromSecondsOfRecording) {
  const std::string cal = "-q calibrate --dataset " + Quote(dataset.string()) + " --out ";
  auto r = RunCommand(Eval(cal + Quote((dir / "plain.json").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = RunCommand(Eval(cal + Quote((dir / "drift.json").string()) + " --fit-drift"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("no drift for"), std::string::npos) << r.out;
  const json plain = json::parse(ReadFile(dir / "plain.json"));
  const json drift = json::parse(ReadFile(dir / "drift.json"));
  EXPECT_EQ(drift["t_hw_s"], plain["t_hw_s"]);
  EXPECT_EQ(drift["drift_ppm"].get<double>(), 0.0);
  ASSERT_TRUE(drift["drift"].is_object()) << drift.dump();
  for (const auto& [device, fit] : drift["drift"].items()) {
    EXPECT_FALSE(fit["fitted"].get<bool>()) << device;
    EXPECT_LT(fit["span_s"].get<double>(), 10.0);
  }
}

TEST_F(AvdEval, ClipPrintsItsEvents) {
  const fs::path session = test::FixturePath("session20");
  // The first clip of the session: with its true device offset and temperature, its first drop
  // is found at its range (later bounces may be found too).
  const json truth = json::parse(ReadFile(session / "truth.json"))["clips"][0];
  const fs::path clip = session / truth["file"].get<std::string>();
  ASSERT_TRUE(fs::exists(clip));
  ASSERT_GE(truth["events"].size(), 1u);
  const json& te = truth["events"][0];
  auto r = RunCommand(Eval("clip " + Quote(clip.string()) + " --json --t-hw-s " +
                           test::Num(truth["t_hw_s"].get<double>()) + " --temperature-c " +
                           test::Num(truth["temperature_c"].get<double>())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_GE(j["events"].size(), 1u) << r.out;
  ASSERT_LE(j["events"].size(), truth["events"].size()) << r.out;
  const json* found = nullptr;
  for (const json& e : j["events"]) {
    if (e["frame_e"] == te["frame_e"]) found = &e;
  }
  ASSERT_NE(found, nullptr) << "no event at frame " << te["frame_e"] << ": " << r.out;
  const json& e = *found;
  for (const char* k :
       {"t_video_s", "t_audio_s", "range_m", "frame_e", "frame_s", "bbox", "confidence"})
    EXPECT_TRUE(e.contains(k)) << k;
  EXPECT_NEAR(e["t_video_s"].get<double>(), te["t_contact_s"].get<double>(), 1e-3);
  EXPECT_NEAR(e["t_audio_s"].get<double>(), te["t_sound_s"].get<double>(), 1e-3);
  EXPECT_NEAR(e["range_m"].get<double>(), te["range_m"].get<double>(), 0.3);
  // What the stages saw: the clip at its analysis size (FitWithin 480), at least one turn and one
  // sound per event reported.
  const cv::Size source(truth["camera"]["width"].get<int>(), truth["camera"]["height"].get<int>());
  const cv::Size analysis = media::FitWithin(source.width, source.height, 480);
  EXPECT_EQ(j["analysis_size"], json::array({analysis.width, analysis.height})) << r.out;
  EXPECT_GE(j["visual_candidates"].get<size_t>(), j["events"].size()) << r.out;
  EXPECT_GE(j["audio_candidates"].get<size_t>(), j["events"].size()) << r.out;
  // --focal-px: with the clip's own focal length the object's size allows its true range; with
  // a 10 px lens the same box would be an object a hand's width away, and no sound fits it.
  const json manifest = json::parse(ReadFile(session / "session.json"));
  const std::string with = "clip " + Quote(clip.string()) + " --json --t-hw-s " +
                           test::Num(truth["t_hw_s"].get<double>()) + " --temperature-c " +
                           test::Num(truth["temperature_c"].get<double>()) + " --focal-px ";
  r = RunCommand(Eval(with + test::Num(manifest["clips"][0]["camera"]["fx_px"].get<double>())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  bool still = false;
  const json bounded = json::parse(r.out);
  for (const json& k : bounded["events"]) still = still || k["frame_e"] == te["frame_e"];
  EXPECT_TRUE(still) << r.out;
  r = RunCommand(Eval(with + "10"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(json::parse(r.out)["events"].empty()) << r.out;
  r = RunCommand(Eval("clip " + Quote(clip.string()) + " --t-hw-s 0.04"));
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(std::to_string(j["events"].size()) + " event(s)"), std::string::npos)
      << r.out;
  r = RunCommand(Eval("clip " + Quote((dir / "none.mov").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("none.mov"), std::string::npos) << r.err;
  r = RunCommand(Eval("clip " + Quote(clip.string()) + " --t-hw-s 0.04 --calibration x.json"));
  EXPECT_EQ(r.exit_code, 2) << "the two are exclusive";
}

}  // namespace
}  // namespace avd
