// avd-build on a long recording (issue 17): one sequence per take of session.json, each with the
// recording's own PTS, its audio slice on the recording's clock, and the truth of its throw.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>

#include "libavd/core/error.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/build.h"
#include "libavd/dataset/manifest.h"
#include "libavd/dataset/reader.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/synth/session.h"
#include "support/test_support.h"
#include "synth/synth_support.h"

namespace avd::dataset {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

class BuildTakes : public ::testing::Test {
 protected:
  // 12 s at 320x180, a throw every 2 s (5 takes at 4 anchors), the audio clock 30 ppm fast.
  static void SetUpTestSuite() {
    dir_ = new test::TempDir;
    synth::GenerateSession(synth::test_helpers::SmallLongRecording(dir_->path() / "long", 11));
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path Session() { return dir_->path() / "long"; }
  static BuildOptions Options(const fs::path& out) {
    BuildOptions b;
    b.sessions = {Session()};
    b.out = out;
    b.progress = false;
    b.frames.crop_width = 96;
    b.frames.crop_height = 96;
    b.split.train = 1;  // every sequence in one split file, to read them all in one place
    b.split.val = 0;
    b.split.test = 0;
    return b;
  }
  static test::TempDir* dir_;
};
test::TempDir* BuildTakes::dir_ = nullptr;

TEST_F(BuildTakes, EachTakeIsASequenceOnTheRecordingsClocks) {
  test::TempDir out;
  const BuildReport rep = Build(Options(out / "avd"));
  const json manifest = json::parse(ReadFile(Session() / "session.json"));
  const json truth = json::parse(ReadFile(Session() / "truth.json"))["clips"][0];
  const json& takes = manifest["clips"][0]["takes"];
  ASSERT_EQ(takes.size(), 5u);
  ASSERT_EQ(rep.sequences, 5);
  EXPECT_TRUE(rep.rejected.empty());

  const fs::path clip = Session() / "clips" / "clip_000.mov";
  const std::vector<media::FrameTimestamp> table = media::ScanVideoTimestamps(clip.string());
  media::AudioReaderOptions ao;
  ao.mono = true;
  ao.sample_rate_hz = 48000;
  const media::AudioBuffer whole = media::ReadAudio(clip.string(), ao);

  const SplitReader train(out / "avd", "train");
  std::map<std::string, std::vector<EventRecord>> events;
  for (const EventRecord& e : train.Events()) events[e.sequence].push_back(e);
  for (size_t k = 0; k < takes.size(); ++k) {
    const json& t = takes[k];
    const std::string id = "synth-seed11.clip_000." + t["id"].get<std::string>();
    SCOPED_TRACE(id);
    const SequenceData s = train.Read(id, /*frames=*/false, /*masks=*/true);
    EXPECT_EQ(s.attrs["take"], t["id"]);
    EXPECT_EQ(s.attrs["anchor"], t["anchor"]) << "the take's own anchor, and its range";
    EXPECT_EQ(s.attrs["material"], t["material"]);
    // The frames of the window, with the recording's PTS.
    const json& tt = truth["takes"][k];
    const auto first = tt["frame_from"].get<size_t>(), last = tt["frame_to"].get<size_t>();
    ASSERT_EQ(s.pts_s.size(), last - first + 1);
    EXPECT_EQ(s.attrs["recording_first_frame"], first);
    for (size_t i = 0; i < s.pts_s.size(); ++i) ASSERT_EQ(s.pts_s[i], table[first + i].pts_s) << i;
    EXPECT_NEAR(s.pts_s.front(), t["t_from_s"].get<double>(), 1e-9);
    EXPECT_NEAR(s.pts_s.back(), t["t_to_s"].get<double>(), 1e-9);
    // Its audio is the recording's, sample for sample, from its first frame to its last.
    ASSERT_EQ(s.audio_rate, 48000);
    const double at = (s.audio_t0_s - whole.t0_s) * 48000;
    ASSERT_NEAR(at, std::round(at), 1e-6) << "on the recording's sample grid";
    const auto from = static_cast<size_t>(std::llround(at));
    EXPECT_LT(s.audio_t0_s - s.pts_s.front(), 1.0 / 48000 + 1e-9);
    EXPECT_GE(s.audio_t0_s, s.pts_s.front() - 1e-9);
    EXPECT_NEAR(static_cast<double>(s.audio.size()) / 48000, s.pts_s.back() - s.pts_s.front(),
                1.0 / 48000 + 1e-9);
    ASSERT_LE(from + s.audio.size(), whole.samples.size());
    size_t differ = 0;
    for (size_t i = 0; i < s.audio.size(); ++i) differ += s.audio[i] != whole.samples[from + i];
    EXPECT_EQ(differ, 0u);
    // The take's own throw: truth's events of take k, their frames counted from the window's.
    ASSERT_FALSE(s.masks.empty());
    std::vector<const json*> own;
    for (const json& e : truth["events"])
      if (e["take"] == k) own.push_back(&e);
    const auto& got = events[id];
    ASSERT_EQ(got.size(), own.size());
    for (size_t j = 0; j < own.size(); ++j) {
      const json& e = *own[j];
      EXPECT_EQ(got[j].event, static_cast<int>(j));
      EXPECT_EQ(got[j].frame_e, e["frame_e"].get<int>() - static_cast<int>(first));
      EXPECT_EQ(s.pts_s[static_cast<size_t>(got[j].frame_e)], e["t_frame_e_s"].get<double>());
      EXPECT_DOUBLE_EQ(got[j].t_audio_s, e["t_sound_s"].get<double>()) << "the drifted clock";
      EXPECT_DOUBLE_EQ(got[j].range_m, e["range_m"].get<double>());
      EXPECT_EQ(got[j].material, t["material"]);
    }
  }
  // Built again: every take and the recording's audio come from the cache.
  const BuildReport again = Build(Options(out / "avd"));
  EXPECT_EQ(again.reused, 5);
}

TEST_F(BuildTakes, TakesOutOfOrderOrOutsideTheRecordingAreNamed) {
  test::TempDir work;
  const fs::path s = work / "s";
  fs::copy(Session(), s, fs::copy_options::recursive);
  json m = json::parse(ReadFile(s / "session.json"));
  json& takes = m["clips"][0]["takes"];
  const json good = takes;
  takes[2]["t_from_s"] = takes[1]["t_to_s"];
  takes[3]["anchor"] = "nowhere";
  WriteFileAtomic(s / "session.json", m.dump(2));
  try {
    LoadSession(s);
    FAIL() << "loaded";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("clips/0/takes/2/t_from_s"), std::string::npos) << msg;
    EXPECT_NE(msg.find("clips/0/takes/3/anchor"), std::string::npos) << msg;
  }
  // A window past the recording's end rejects that take alone.
  takes = good;
  takes[4]["t_from_s"] = 50.0;
  takes[4]["t_to_s"] = 51.0;
  WriteFileAtomic(s / "session.json", m.dump(2));
  BuildOptions o = Options(work / "avd");
  o.sessions = {s};
  const BuildReport rep = Build(o);
  EXPECT_EQ(rep.sequences, 4);
  ASSERT_EQ(rep.rejected.size(), 1u);
  EXPECT_NE(rep.rejected[0].reason.find("take t004: 0 frame(s) between t_from_s 50"),
            std::string::npos)
      << rep.rejected[0].reason;
}

// A recording that lists no takes is cut by the build's cutter when it is longer than
// cut_after_s: its windows, snapped to the frames and sharing none, become takes w000, ...; one
// in which the cutter finds nothing is rejected with the reason, a short one is left whole.
TEST_F(BuildTakes, ALongRecordingThatListsNoTakesIsCutByTheCutter) {
  test::TempDir work;
  const fs::path s = work / "s";
  fs::copy(Session(), s, fs::copy_options::recursive);
  json m = json::parse(ReadFile(s / "session.json"));
  m["clips"][0].erase("takes");
  WriteFileAtomic(s / "session.json", m.dump(2));
  BuildOptions o = Options(work / "avd");
  o.sessions = {s};
  std::vector<std::pair<double, double>> windows = {{1.0, 2.0}, {1.5, 3.0001}, {5.0, 5.001}};
  o.cutter = {"fixed", "1", [&](const fs::path&, double) { return windows; }};
  o.cut_after_s = 5;  // the recording is 12 s
  const BuildReport rep = Build(o);
  ASSERT_EQ(rep.sequences, 2) << "the third window holds no two frames";
  const SplitReader train(work / "avd", "train");
  const std::vector<double> a = train.Pts("synth-seed11.clip_000.w000");
  const std::vector<double> b = train.Pts("synth-seed11.clip_000.w001");
  EXPECT_DOUBLE_EQ(a.front(), 1.0);
  EXPECT_DOUBLE_EQ(a.back(), 2.0);
  const auto table = media::ScanVideoTimestamps((s / "clips" / "clip_000.mov").string());
  const auto next =
      std::upper_bound(table.begin(), table.end(), 2.0,
                       [](double t, const media::FrameTimestamp& f) { return t < f.pts_s; });
  ASSERT_NE(next, table.end());
  EXPECT_EQ(b.front(), next->pts_s) << "the frame after the window before's last";
  EXPECT_NEAR(b.back(), 3.0, 1e-9);
  // Nothing to cut, or a cutter that fails: that recording is rejected with the reason (here
  // the only one, so nothing is accepted and nothing written).
  windows.clear();
  o.out = work / "none";
  const auto rejected_for = [&](const std::string& why) {
    try {
      Build(o);
      ADD_FAILURE() << "built";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  };
  rejected_for("no candidate sound in it");
  o.cutter.cut = [](const fs::path&, double) -> std::vector<std::pair<double, double>> {
    throw Error("pipeline", "no audio stream");
  };
  rejected_for("cutting it into windows around its sounds (fixed): pipeline: no audio stream");
  // Under cut_after_s: one sequence, the whole clip.
  o.cut_after_s = 60;
  o.out = work / "whole";
  const BuildReport whole = Build(o);
  EXPECT_EQ(whole.sequences, 1);
  EXPECT_EQ(SplitReader(work / "whole", "train").Pts("synth-seed11.clip_000").size(), 12u * 240u);
}

}  // namespace
}  // namespace avd::dataset
