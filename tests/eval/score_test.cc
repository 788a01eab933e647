// Event matching and scoring (eval/score.cc, eval/report.cc): found / missed / false positives, the
// bracket per fps and its slack, the report.
#include "libavd/eval/score.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/eval/predictions.h"
#include "libavd/eval/report.h"
#include "libavd/eval/report_page.h"
#include "support/test_support.h"

namespace avd::eval {
namespace {
using nlohmann::json;

// Two sequences with exact truth: s1 has events at 0.5 s and 1.0 s (the second inaudible),
// s2 one at 0.7 s. Frames every 1/240 s from 0.
GroundTruth TwoSequences() {
  GroundTruth g;
  g.dataset = "unit";
  g.split = "test";
  auto seq = [](const std::string& id, std::vector<std::pair<double, double>> events) {
    SequenceTruth s;
    s.id = id;
    s.material = "wood";
    for (int i = 0; i < 480; ++i) s.pts_s.push_back(i / 240.0);
    int k = 0;
    for (const auto& [t, r] : events) {
      TruthEvent e;
      e.sequence = id;
      e.event = k++;
      e.truth = true;
      e.t_video_s = t;
      e.t_audio_s = t + r / 343.0;
      e.frame_e = static_cast<int>(std::floor(t * 240));
      e.frame_s = e.frame_e + 1;
      e.t_frame_e_s = s.pts_s[static_cast<size_t>(e.frame_e)];
      e.t_frame_s_s = s.pts_s[static_cast<size_t>(e.frame_s)];
      e.range_m = r;
      e.material = "wood";
      e.bbox = cv::Rect(10, 10, 20, 20);
      s.events.push_back(e);
    }
    return s;
  };
  g.sequences.push_back(seq("s1", {{0.5011, 5.0}, {1.0007, 40.0}}));
  g.sequences.back().events[1].audible = false;
  g.sequences.push_back(seq("s2", {{0.7003, 20.0}}));
  g.sequences.back().zed_range_m = 23.0;
  return g;
}

Prediction At(const std::string& seq, double t, double r, cv::Rect box = cv::Rect(10, 10, 20, 20)) {
  Prediction p;
  p.sequence = seq;
  p.t_video_s = t;
  p.range_m = r;
  p.bbox = box;
  p.fps = 240;
  p.interp = "flow";
  return p;
}

const json& Group(const json& report, const std::string& method, double fps) {
  for (const json& g : report["groups"]) {
    if (g["method"] == method && g["fps"].get<double>() == fps) return g;
  }
  throw std::runtime_error("no group");
}

TEST(Score, FoundMissedAndFalsePositives) {
  const GroundTruth g = TwoSequences();
  std::vector<Prediction> ps = {
      At("s1", 0.5013, 5.5),  // found: in the bracket, same box
      At("s2", 0.7003, 19.0,
         cv::Rect(60, 60, 20, 20)),  // matched in time, box elsewhere: not found
      At("s2", 0.3, 8.0),            // nothing near it: a false positive
  };
  const ScoreResult r = Score(g, ps, {});
  const json& grp = Group(r.report, "fbdepth", 240);
  const json& ev = grp["events"];
  EXPECT_EQ(ev["truth"], 3);
  EXPECT_EQ(ev["audible"], 2);
  EXPECT_EQ(ev["predicted"], 3);
  EXPECT_EQ(ev["found"], 1);
  EXPECT_DOUBLE_EQ(ev["recall"].get<double>(), 0.5);
  EXPECT_NEAR(ev["precision"].get<double>(), 1.0 / 3, 1e-12);
  // Depth over both matched audible events, found or not.
  EXPECT_EQ(grp["depth"]["all"]["n"], 2);
  EXPECT_NEAR(grp["depth"]["all"]["abs_err_m"].get<double>(), (0.5 + 1.0) / 2, 1e-12);
  EXPECT_EQ(grp["depth"]["close"]["n"], 1);
  EXPECT_EQ(grp["depth"]["mid"]["n"], 1);
  EXPECT_EQ(grp["depth"]["far"]["n"], 0);
  EXPECT_NEAR(grp["temporal"]["video_ms"]["median_ms"].get<double>(), 0.1, 1e-6);
  // Every miss is listed, with why.
  ASSERT_EQ(grp["missed"].size(), 2u);
  EXPECT_NE(grp["missed"][0]["reason"].get<std::string>().find("no prediction"), std::string::npos);
  EXPECT_NE(grp["missed"][1]["reason"].get<std::string>().find("IoU"), std::string::npos);
  // The ZED row scores the one sequence that has a ZED range.
  EXPECT_NEAR(Group(r.report, "zed", 0)["depth"]["all"]["abs_err_m"].get<double>(), 3.0, 1e-12);
  // events.csv: header + 2 matched + 1 missed + 1 unmatched prediction.
  EXPECT_EQ(r.csv.size(), 5u);
  for (const auto& row : r.csv) EXPECT_EQ(row.size(), r.csv[0].size());
}

TEST(Score, ARangeAloneIsScoredForDepthButNeverFound) {
  // A model that predicts only a range (no time, no mask, no box): its depth counts, but an
  // event is found only with a time in the bracket and an overlap (Table IV), so not here.
  const GroundTruth g = TwoSequences();
  std::vector<Prediction> ps(2);
  for (Prediction& p : ps) p.interp = "flow";
  ps[0].sequence = "s1";
  ps[0].range_m = 5.2;
  ps[1].sequence = "s2";
  ps[1].range_m = 20.5;
  const ScoreResult r = Score(g, ps, {});
  const json& grp = Group(r.report, "fbdepth", 0);
  EXPECT_EQ(grp["events"]["found"], 0);
  EXPECT_EQ(grp["depth"]["all"]["n"], 2);
  EXPECT_NEAR(grp["depth"]["all"]["abs_err_m"].get<double>(), (0.2 + 0.5) / 2, 1e-12);
  ASSERT_EQ(grp["missed"].size(), 3u);
  EXPECT_NE(grp["missed"][0]["reason"].get<std::string>().find("no t_video_s"), std::string::npos)
      << grp["missed"][0];
}

TEST(Score, BracketFollowsTheFps) {
  // A 60 fps run's bracket is four source frames wide: 6 ms late is inside it, not inside 240's
  // (even with its quarter-frame slack).
  const GroundTruth g = TwoSequences();
  Prediction p60 = At("s1", 0.5011 + 0.006, 5.0);
  p60.fps = 60;
  Prediction p240 = p60;
  p240.fps = 240;
  const ScoreResult r = Score(g, {p60, p240}, {});
  EXPECT_EQ(Group(r.report, "fbdepth", 60)["events"]["found"], 1);
  EXPECT_EQ(Group(r.report, "fbdepth", 240)["events"]["found"], 0);
  EXPECT_NE(
      Group(r.report, "fbdepth", 240)["missed"][0]["reason"].get<std::string>().find("bracket"),
      std::string::npos);
}

TEST(Score, BracketSlackIsAQuarterFrameAndStrictCountsToo) {
  // The contact at 0.5011 s lies just after the frame at 0.5 s: 0.3 ms before that frame is
  // inside the slack (a quarter of 4.17 ms) but not strictly in the bracket; 1.5 ms before is out.
  const GroundTruth g = TwoSequences();
  const ScoreResult near = Score(g, {At("s1", 0.5 - 0.0003, 5.0)}, {});
  EXPECT_EQ(Group(near.report, "fbdepth", 240)["events"]["found"], 1);
  EXPECT_DOUBLE_EQ(Group(near.report, "fbdepth", 240)["events"]["recall_strict"].get<double>(),
                   0.0);
  EXPECT_DOUBLE_EQ(Group(near.report, "fbdepth", 240)["events"]["recall"].get<double>(), 0.5);
  const ScoreResult far = Score(g, {At("s1", 0.5 - 0.0015, 5.0)}, {});
  EXPECT_EQ(Group(far.report, "fbdepth", 240)["events"]["found"], 0);
  ScoreOptions strict;
  strict.bracket_slack_frac = 0;
  EXPECT_EQ(Group(Score(g, {At("s1", 0.5 - 0.0003, 5.0)}, strict).report, "fbdepth",
                  240)["events"]["found"],
            0);
}

TEST(Score, ReportValidatesAndRenders) {
  test::TempDir dir;
  const ScoreResult r = Score(TwoSequences(), {At("s1", 0.5013, 5.5)}, {});
  WriteReport(dir.path(), r);
  const std::string md = ReadFile(dir / "report.md");
  EXPECT_NE(md.find("Table III"), std::string::npos);
  EXPECT_NE(md.find("Table IV"), std::string::npos);
  EXPECT_NE(md.find("ZED stereo"), std::string::npos);
  EXPECT_TRUE(std::filesystem::exists(dir / "events.csv"));
  EXPECT_TRUE(std::filesystem::exists(dir / "report.json"));
}

// A long recording's ranges carry the audio clock's drift term (issue 17): the report gives
// each run's depth with it and without it (the range grows by drift_s (1/v - 1/c)^-1), and the
// page plots both against the time in the recording.
TEST(Score, TheDriftTermIsScoredWithAndWithout) {
  GroundTruth g = TwoSequences();
  for (SequenceTruth& s : g.sequences)
    for (TruthEvent& e : s.events) e.temperature_c = 20;
  std::vector<Prediction> ps = {At("s1", 0.5013, 5.5), At("s2", 0.7003, 19.0)};
  ps[0].drift_s = 0.004;
  ps[1].drift_s = -0.002;
  const double v = 331.3 * std::sqrt(1 + 20 / 273.15), k = 1 / (1 / v - 1 / 299792458.0);
  const ScoreResult r = Score(g, ps, {});
  const json& grp = Group(r.report, "fbdepth", 240);
  ASSERT_TRUE(grp.contains("drift"));
  EXPECT_EQ(grp["drift"]["events"], 2);
  EXPECT_NEAR(grp["drift"]["depth"]["abs_err_m"].get<double>(), (0.5 + 1.0) / 2, 1e-9);
  EXPECT_NEAR(grp["drift"]["depth_no_drift"]["abs_err_m"].get<double>(),
              (std::abs(5.5 + 0.004 * k - 5) + std::abs(19.0 - 0.002 * k - 20)) / 2, 1e-9);
  const auto col = [&](const std::string& name) {
    return static_cast<size_t>(std::find(r.csv[0].begin(), r.csv[0].end(), name) -
                               r.csv[0].begin());
  };
  ASSERT_LT(col("range_no_drift_m"), r.csv[0].size());
  EXPECT_NEAR(std::stod(r.csv[1][col("range_no_drift_m")]), 5.5 + 0.004 * k, 1e-6);
  EXPECT_EQ(std::stod(r.csv[1][col("drift_s")]), 0.004);
  test::TempDir dir;
  WriteReport(dir.path(), r);
  EXPECT_NE(ReadFile(dir / "report.md").find("## Audio clock drift"), std::string::npos);
  EXPECT_NE(ReportHtml(r.report, r.csv, {}, false).find("fig-drift"), std::string::npos);
  // Without a drift term there is neither.
  const ScoreResult plain = Score(g, {At("s1", 0.5013, 5.5)}, {});
  EXPECT_FALSE(Group(plain.report, "fbdepth", 240).contains("drift"));
  EXPECT_EQ(ReportHtml(plain.report, plain.csv, {}, false).find("fig-drift"), std::string::npos);
}

TEST(Score, OptionsAreChecked) {
  ScoreOptions o;
  o.bins_m = {30, 10};
  EXPECT_THROW(Score(TwoSequences(), {}, o), Error);
}

}  // namespace
}  // namespace avd::eval
