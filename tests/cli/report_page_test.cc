// The report page of avd-eval run (issue 16): index.html and a strip for every events.csv row,
// and each strip's marks where events.csv puts them: the metadata's times equal the table's, its
// pixel columns follow its axis, and the PNG holds each mark's colour at that column.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <set>
#include <sstream>
#include <string>

#include "libavd/core/paths.h"
#include "libavd/dataset/reader.h"
#include "libavd/eval/strip.h"
#include "support/test_support.h"

namespace avd {
namespace {
using nlohmann::json;
using test::Quote;
using test::RunCommand;
namespace fs = std::filesystem;

std::vector<std::vector<std::string>> ReadCsv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(ReadFile(p));
  for (std::string line; std::getline(in, line);) {
    std::vector<std::string> cells;
    std::string cell;
    std::istringstream l(line);
    while (std::getline(l, cell, ',')) cells.push_back(cell);
    if (!line.empty() && line.back() == ',') cells.emplace_back();
    rows.push_back(cells);
  }
  return rows;
}

TEST(ReportPage, EveryRowHasAStripWhoseMarksAreTheTables) {
  const fs::path dataset = test::FixturePath("dataset20");
  if (dataset.empty()) GTEST_SKIP() << "needs the fixture_dataset20 CTest fixture";
  test::TempDir dir;
  const fs::path out = dir / "report";
  const auto r = RunCommand(
      Quote(test::ToolPath("avd-eval").string()) + " -q run --dataset " + Quote(dataset.string()) +
      " --split train --fps 60,240 --interp flow,none --report " + Quote(out.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const std::string html = ReadFile(out / "index.html");
  for (const char* id : {"id=\"tables\"", "id=\"figures\"", "id=\"events\"", "fig-error-range",
                         "fig-materials", "fig-temporal", "fig-recall", "events-table"})
    EXPECT_NE(html.find(id), std::string::npos) << id;
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"))
      << "the page fetches nothing";
  const auto csv = ReadCsv(out / "events.csv");
  ASSERT_GT(csv.size(), 10u);
  std::map<std::string, size_t> col;
  for (size_t i = 0; i < csv[0].size(); ++i) col[csv[0][i]] = i;
  // The strip of each row: SEQUENCE_EVENT, or SEQUENCE_fpK for the K-th unmatched prediction.
  std::set<std::string> names;
  std::map<std::string, int> fp;
  int unmatched = 0, missed = 0;
  for (size_t i = 1; i < csv.size(); ++i) {
    const std::string& seq = csv[i][col["sequence"]];
    const std::string& ev = csv[i][col["event"]];
    names.insert(ev.empty() ? seq + "_fp" + std::to_string(++fp[seq]) : seq + "_" + ev);
    unmatched += ev.empty();
    missed += !ev.empty() && csv[i][col["matched"]] == "0";
    EXPECT_NE(html.find("events/" + *names.rbegin() + ".png"), std::string::npos);
  }
  EXPECT_GT(missed, 0) << "the fixture's run misses some events: their strips are tested too";
  size_t pngs = 0;
  for (const auto& e : fs::directory_iterator(out / "events"))
    pngs += e.path().extension() == ".png";
  EXPECT_EQ(pngs, names.size());
  int marks_checked = 0;
  for (const std::string& name : names) {
    SCOPED_TRACE(name);
    const json meta = json::parse(ReadFile(out / "events" / (name + ".json")));
    const cv::Mat img = cv::imread((out / "events" / (name + ".png")).string());
    ASSERT_FALSE(img.empty());
    EXPECT_EQ(img.cols, meta["width"].get<int>());
    EXPECT_EQ(img.rows, meta["height"].get<int>());
    const json& row = meta["row"];
    const json& axis = meta["axis"];
    const double t0 = axis["t0_s"], px_per_s = axis["px_per_s"], x0 = axis["x0_px"];
    std::map<std::string, std::string> want = {{"t_video_pred", "t_video_pred_s"},
                                               {"t_audio_pred", "t_audio_pred_s"},
                                               {"t_video_true", "t_video_true_s"},
                                               {"t_audio_true", "t_audio_true_s"}};
    for (const json& m : meta["marks"]) {
      const std::string n = m["name"];
      const double t = m["t_s"];
      if (want.count(n)) {
        const std::string v = row[want[n]];
        ASSERT_FALSE(v.empty()) << n << " is marked where events.csv has no time";
        EXPECT_NEAR(t, std::stod(v), 1e-6) << n;  // 1 px is ~0.2 ms here
      }
      const int x = m["x_px"];
      EXPECT_EQ(x, static_cast<int>(std::lround(x0 + (t - t0) * px_per_s))) << n;
      if (!m["drawn"].get<bool>()) continue;
      const int y = axis["ruler_y_px"][n];
      const cv::Scalar c = eval::MarkColor(n == "t_video_pred"   ? eval::MarkKind::kVideoPred
                                           : n == "t_video_true" ? eval::MarkKind::kVideoTrue
                                           : n == "t_audio_pred" ? eval::MarkKind::kAudioPred
                                           : n == "t_audio_true" ? eval::MarkKind::kAudioTrue
                                                                 : eval::MarkKind::kOffset);
      const cv::Vec3b px = img.at<cv::Vec3b>(y, x);
      EXPECT_EQ(px, cv::Vec3b(uchar(c[0]), uchar(c[1]), uchar(c[2]))) << n << " at x " << x;
      ++marks_checked;
    }
    // Every time events.csv gives the row is marked.
    for (const auto& [mark, key] : want) {
      if (row[key].get<std::string>().empty()) continue;
      bool found = false;
      for (const json& m : meta["marks"]) found |= m["name"] == mark;
      EXPECT_TRUE(found) << mark;
    }
  }
  EXPECT_GT(marks_checked, 3 * static_cast<int>(names.size()));
  EXPECT_GT(unmatched + missed, 0);
  // score makes the page too; --no-strips leaves the strips out and the rows open nothing.
  const fs::path scored = dir / "scored";
  const auto s = RunCommand(Quote(test::ToolPath("avd-eval").string()) + " -q score --dataset " +
                            Quote(dataset.string()) + " --split train --predictions " +
                            Quote((out / "predictions.jsonl").string()) + " --report " +
                            Quote(scored.string()) + " --no-strips");
  ASSERT_EQ(s.exit_code, 0) << s.err;
  EXPECT_FALSE(fs::exists(scored / "events"));
  const std::string page = ReadFile(scored / "index.html");
  EXPECT_NE(page.find("fig-error-range"), std::string::npos);
  EXPECT_EQ(page.find("data-strip="), std::string::npos);
}

// avd-eval clip --strip DIR: a strip per event found, its marks the printed event's times.
TEST(ReportPage, ClipStripsMarkTheClipsEvents) {
  const fs::path session = test::FixturePath("session20");
  if (session.empty()) GTEST_SKIP() << "needs the fixture_session20 CTest fixture";
  const json truth = json::parse(ReadFile(session / "truth.json"))["clips"][0];
  const fs::path clip = session / truth["file"].get<std::string>();
  test::TempDir dir;
  const auto r =
      RunCommand(Quote(test::ToolPath("avd-eval").string()) + " clip " + Quote(clip.string()) +
                 " --json --t-hw-s 0.03 --strip " + Quote((dir / "strips").string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const json events = json::parse(r.out)["events"];
  ASSERT_GE(events.size(), 1u) << r.out;
  const std::string stem = clip.stem().string();
  for (size_t k = 0; k < events.size(); ++k) {
    const fs::path png = dir / "strips" / (stem + "_" + std::to_string(k + 1) + ".png");
    ASSERT_TRUE(fs::exists(png)) << png;
    const json meta = json::parse(ReadFile(png.parent_path() / (png.stem().string() + ".json")));
    std::map<std::string, double> t;
    for (const json& m : meta["marks"]) t[m["name"]] = m["t_s"];
    EXPECT_NEAR(t["t_video_pred"], events[k]["t_video_s"].get<double>(), 1e-9);
    EXPECT_NEAR(t["t_audio_pred"], events[k]["t_audio_s"].get<double>(), 1e-9);
    EXPECT_NEAR(t["t_offset"], events[k]["t_video_s"].get<double>() + 0.03, 1e-9);
    EXPECT_EQ(meta["frames"].size(), 8u) << "4 frames a side";
    EXPECT_FALSE(cv::imread(png.string()).empty());
  }
}

// The strips' audio (SplitReader::Audio): a window read chunk by chunk is the track's own
// samples, clamped at the track's ends (a delta sequence's is its composed Read, sliced).
TEST(ReportPage, AudioWindowsAreTheTracksOwnSamples) {
  for (const char* name : {"dataset20"}) {
    SCOPED_TRACE(name);
    const fs::path d = test::FixturePath(name);
    if (d.empty() || !fs::exists(d / "dataset.json")) GTEST_SKIP() << "needs the CTest fixtures";
    const dataset::SplitReader rd(d, "train");
    ASSERT_FALSE(rd.ids().empty());
    for (size_t k = 0; k < rd.ids().size(); k += 3) {
      const std::string& id = rd.ids()[k];
      const dataset::SequenceData s = rd.Read(id, false, false);
      const double dur = static_cast<double>(s.audio.size()) / s.audio_rate;
      for (const auto& [a, b] :
           {std::pair{0.1, 0.4}, {dur - 0.3, dur + 1.0}, {-1.0, 0.05}, {0.0, dur}, {1.3, 1.3}}) {
        const auto w = rd.Audio(id, s.audio_t0_s + a, s.audio_t0_s + b);
        const int64_t first = std::llround((w.t0_s - s.audio_t0_s) * s.audio_rate);
        ASSERT_GE(first, 0);
        ASSERT_LE(first + static_cast<int64_t>(w.samples.size()),
                  static_cast<int64_t>(s.audio.size()));
        EXPECT_EQ(w.rate, s.audio_rate);
        EXPECT_TRUE(std::equal(w.samples.begin(), w.samples.end(), s.audio.begin() + first))
            << id << " " << a << ".." << b;
        const double want = std::clamp(b, 0.0, dur) - std::clamp(a, 0.0, dur);
        EXPECT_NEAR(static_cast<double>(w.samples.size()) / s.audio_rate, want, 1.5 / s.audio_rate);
      }
    }
  }
}

}  // namespace
}  // namespace avd
