// avd-augment on the 20-clip synthetic dataset (CTest fixture dataset20), checked against the
// source's exact truth.
#include "libavd/augment/augment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/reader.h"
#include "support/test_support.h"

namespace avd::augment {
namespace {
using nlohmann::json;
namespace fs = std::filesystem;

class AugmentTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // The CTest fixtures: dataset20 (avd-build), and avd-augment's delta and full runs of it
    // with Options()'s settings (fixture_augment20_delta, fixture_augment20_full).
    source_ = test::FixturePath("dataset20");
    delta_ = test::FixturePath("augment20-delta");
    full_ = test::FixturePath("augment20-full");
    for (const fs::path& p : {source_, delta_, full_}) {
      ASSERT_TRUE(!p.empty() && fs::exists(p / "dataset.json"))
          << "needs the CTest fixtures dataset20 and augment20 (run through ctest)";
    }
    dir_ = new test::TempDir;
  }
  static void TearDownTestSuite() { delete dir_; }

  static AugmentOptions Options(const fs::path& out, Store store) {
    AugmentOptions o;
    o.dataset = source_;
    o.out = out;
    o.count = 8;  // as the fixtures' command lines (tests/CMakeLists.txt)
    o.seed = 3;
    o.store = store;
    o.jobs = 2;
    o.progress = false;
    return o;
  }
  static fs::path Run(const std::string& name, Store store) {
    return Augment(Options(*dir_ / name, store)).out;
  }
  static std::vector<std::string> Splits() { return {"train", "val", "test"}; }

  static inline test::TempDir* dir_ = nullptr;
  static inline fs::path source_, delta_, full_;
};

TEST_F(AugmentTest, DeltaComposesToTheBytesOfTheFullCopy) {
  int seen = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader d(delta_, split), f(full_, split);
    ASSERT_EQ(d.ids(), f.ids());
    for (const std::string& id : d.ids()) {
      ASSERT_TRUE(d.IsDelta(id));
      ASSERT_FALSE(f.IsDelta(id));
      const dataset::SequenceData a = d.Read(id), b = f.Read(id);
      ASSERT_EQ(a.frames_rgb.size(), b.frames_rgb.size());
      for (size_t i = 0; i < a.frames_rgb.size(); ++i) {
        ASSERT_EQ(cv::norm(a.frames_rgb[i], b.frames_rgb[i], cv::NORM_INF), 0) << id << " " << i;
        ASSERT_EQ(cv::norm(a.masks[i], b.masks[i], cv::NORM_INF), 0) << id << " " << i;
      }
      EXPECT_EQ(a.audio, b.audio) << id;  // float for float
      EXPECT_EQ(a.pts_s, b.pts_s);
      const auto ma = d.Masks(id, 100, 120), mb = f.Masks(id, 100, 120);
      ASSERT_EQ(ma.size(), mb.size());
      for (const auto& [k, m] : ma) EXPECT_EQ(cv::norm(m, mb.at(k), cv::NORM_INF), 0);
      ++seen;
    }
    EXPECT_EQ(d.Events(), f.Events());
  }
  EXPECT_EQ(seen, 8);  // --count is reached exactly
}

TEST_F(AugmentTest, BasesAndSourcesComeFromTheSequenceSplit) {
  for (const std::string& split : Splits()) {
    const dataset::SplitReader src(source_, split), d(delta_, split);
    const std::set<std::string> here(src.ids().begin(), src.ids().end());
    for (const std::string& id : d.ids()) {
      const json a = d.Attrs(id);
      EXPECT_TRUE(here.count(a["base_sequence"].get<std::string>())) << id;
      const json sources = json::parse(a["paste_sources"].get<std::string>());
      EXPECT_FALSE(sources.empty()) << id;
      for (const json& s : sources) EXPECT_TRUE(here.count(s.get<std::string>())) << id << " " << s;
      EXPECT_EQ(a["split"], split);
    }
  }
}

// The pasted event of label `label` in sequence `a`: its source's events and the draw.
struct Draw {
  std::string source;
  int shift_frames = 0;
  double dx = 0, dy = 0;
  std::vector<double> shift_s;
};
Draw DrawOf(const json& attrs, int label) {
  const json p = json::parse(attrs["paste_draws"].get<std::string>())["pastes"][label - 2];
  return {p["source"], p["shift_frames"], p["dx_px"], p["dy_px"],
          p["shift_s"].get<std::vector<double>>()};
}

TEST_F(AugmentTest, PastedEventsKeepTheirLightToSoundDelayAndTheirSoundIsTheSources) {
  int pasted = 0, heard = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader src(source_, split), d(delta_, split);
    std::map<std::string, std::vector<dataset::EventRecord>> src_events;
    for (const auto& e : src.Events()) src_events[e.sequence].push_back(e);
    const std::vector<dataset::EventRecord> all = d.Events();
    for (const dataset::EventRecord& e : all) {
      if (e.mask_label < 2) continue;
      const json a = d.Attrs(e.sequence);
      const Draw w = DrawOf(a, e.mask_label);
      // The source event it came from: shifted exactly by its draw, in video and audio alike.
      const dataset::EventRecord* from = nullptr;
      size_t j = 0;
      auto evs = src_events.at(w.source);
      std::sort(evs.begin(), evs.end(),
                [](const auto& x, const auto& y) { return x.t_audio_s < y.t_audio_s; });
      for (size_t k = 0; k < evs.size(); ++k) {
        if (evs[k].frame_e + w.shift_frames == e.frame_e) {
          from = &evs[k];
          j = k;
        }
      }
      ASSERT_NE(from, nullptr) << e.sequence << " label " << e.mask_label;
      EXPECT_DOUBLE_EQ(e.t_video_s - from->t_video_s, w.shift_s[j]);
      EXPECT_NEAR((e.t_audio_s - e.t_video_s) - (from->t_audio_s - from->t_video_s), 0, 1e-12);
      EXPECT_EQ(e.range_m, from->range_m);
      ++pasted;
      // The sound: composed minus base equals the source's samples from the onset on (whole
      // sample shifts here: 240 fps frames are 200 samples), where no other pasted object's
      // sound (up to max_s = 0.4 s long) is still ringing.
      bool alone = true;
      for (const dataset::EventRecord& o : all) {
        if (o.sequence == e.sequence && o.mask_label >= 2 && o.mask_label != e.mask_label &&
            o.t_audio_s > e.t_audio_s - 0.4 && o.t_audio_s < e.t_audio_s + 0.011)
          alone = false;
      }
      if (!alone) continue;
      const dataset::SequenceData mix = d.Read(e.sequence, false, false);
      const dataset::SequenceData base = src.Read(a["base_sequence"], false, false);
      const dataset::SequenceData orig = src.Read(w.source, false, false);
      const auto on_new = std::llround((e.t_audio_s - mix.audio_t0_s) * mix.audio_rate);
      const auto on_src = std::llround((from->t_audio_s - orig.audio_t0_s) * orig.audio_rate);
      const float scale = static_cast<float>(a["audio_scale"].get<double>());
      double worst = 0, peak = 0;
      for (int k = 0; k < 480; ++k) {
        const double got = mix.audio[size_t(on_new + k)] / scale - base.audio[size_t(on_new + k)];
        worst = std::max(worst, std::abs(got - orig.audio[size_t(on_src + k)]));
        peak = std::max(peak, double(std::abs(orig.audio[size_t(on_src + k)])));
      }
      EXPECT_LT(worst, 1e-5 + 1e-5 * peak) << e.sequence << " label " << e.mask_label;
      ++heard;
    }
  }
  EXPECT_GT(pasted, 4);
  EXPECT_GT(heard, 2);
}

TEST_F(AugmentTest, PastedMasksAreTheShiftedSourceMasks) {
  int checked = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader src(source_, split), d(delta_, split);
    for (const dataset::EventRecord& e : d.Events()) {
      if (e.mask_label < 2) continue;
      const Draw w = DrawOf(d.Attrs(e.sequence), e.mask_label);
      const cv::Mat got = d.Masks(e.sequence, e.frame_e, e.frame_e).at(e.frame_e) == e.mask_label;
      const cv::Mat from =
          src.Masks(w.source, e.frame_e - w.shift_frames, e.frame_e - w.shift_frames)
              .begin()
              ->second > 0;
      cv::Mat want = cv::Mat::zeros(from.size(), CV_8U);
      const cv::Mat shift = (cv::Mat_<double>(2, 3) << 1, 0, w.dx, 0, 1, w.dy);
      cv::warpAffine(from, want, shift, from.size(), cv::INTER_NEAREST);
      // Never outside the moved source mask; all of it unless a later object covers a part.
      EXPECT_EQ(cv::countNonZero(got & ~want), 0) << e.sequence;
      const cv::Mat later = d.Masks(e.sequence, e.frame_e, e.frame_e).at(e.frame_e) > e.mask_label;
      if (cv::countNonZero(later & want) == 0) {
        EXPECT_EQ(cv::countNonZero(want & ~got), 0) << e.sequence << " label " << e.mask_label;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 2);
}

TEST_F(AugmentTest, ObjectsStayApartAndSoundsKeepTheOrderOfTheirContacts) {
  // The default placement (placement.min_gap_px 4, placement.keep_order): in every frame, the
  // boxes of two objects are at least 4 px apart (across or up and down), and the sequence's
  // sounds come in the order of their contacts.
  int frames_with_two = 0, pairs_of_events = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader d(delta_, split);
    const std::vector<dataset::EventRecord> events = d.Events();
    for (const std::string& id : d.ids()) {
      const int n = static_cast<int>(d.Pts(id).size());
      for (const auto& [k, m] : d.Masks(id, 0, n - 1)) {
        std::vector<cv::Rect> boxes;
        for (int label = 1; label < 8; ++label) {
          const cv::Rect b = cv::boundingRect(m == label);
          if (!b.empty()) boxes.push_back(b);
        }
        frames_with_two += boxes.size() >= 2;
        for (size_t i = 0; i < boxes.size(); ++i) {
          for (size_t j = i + 1; j < boxes.size(); ++j) {
            const cv::Rect &a = boxes[i], &b = boxes[j];
            // Pixel spans [x, br): the gap is the count of free columns (rows) between them;
            // the boxes were placed with a sub-pixel margin, so one less may show.
            const int gx = std::max(a.x, b.x) - std::min(a.br().x, b.br().x);
            const int gy = std::max(a.y, b.y) - std::min(a.br().y, b.br().y);
            EXPECT_GE(std::max(gx, gy), 3) << id << " frame " << k;
          }
        }
      }
      for (const auto& x : events) {
        for (const auto& y : events) {
          if (x.sequence != id || y.sequence != id || x.mask_label >= y.mask_label) continue;
          ++pairs_of_events;
          EXPECT_EQ(x.t_video_s < y.t_video_s, x.t_audio_s < y.t_audio_s)
              << id << " events " << x.event << " and " << y.event;
        }
      }
    }
  }
  EXPECT_GT(frames_with_two, 100);
  EXPECT_GT(pairs_of_events, 4);
}

TEST_F(AugmentTest, BaseAirHearsPastedSoundsAtTheBasesSpeedOfSound) {
  // --base-air: a pasted event's light-to-sound delay becomes its range over the speed of sound
  // at the base's temperature (the fixtures' clips range from 2 to 34 °C), and its label takes
  // that temperature; the base's own events are as they were.
  AugmentOptions o = Options(*dir_ / "air", Store::kDelta);
  o.base_air = true;
  o.count = 4;
  const fs::path out = Augment(o).out;
  int pasted = 0, warmer = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader src(source_, split), d(out, split);
    std::map<std::string, std::vector<dataset::EventRecord>> src_events;
    for (const auto& e : src.Events()) src_events[e.sequence].push_back(e);
    for (const dataset::EventRecord& e : d.Events()) {
      const json a = d.Attrs(e.sequence);
      const double t_base = a["temperature_c"].get<double>();
      EXPECT_DOUBLE_EQ(e.temperature_c, t_base) << e.sequence;
      if (e.mask_label < 2) continue;
      const Draw w = DrawOf(a, e.mask_label);
      for (const auto& from : src_events.at(w.source)) {
        if (from.frame_e + w.shift_frames != e.frame_e) continue;
        ++pasted;
        warmer += std::abs(from.temperature_c - t_base) > 1;
        // Light to sound: range·(1/v − 1/c) through the base's air, as the source's was through
        // its own.
        const auto delay = [](double r, double t_c) {
          return r / SpeedOfSound(t_c) - r / kSpeedOfLight_m_s;
        };
        EXPECT_NEAR((from.t_audio_s - from.t_video_s) - delay(from.range_m, from.temperature_c),
                    from.t_hw_s, 2e-6)
            << "the source's own delay";
        EXPECT_NEAR((e.t_audio_s - e.t_video_s) - delay(e.range_m, t_base), from.t_hw_s, 2e-6)
            << e.sequence << " label " << e.mask_label;
      }
    }
  }
  EXPECT_GT(pasted, 2);
  EXPECT_GT(warmer, 0) << "no pasted object from another temperature: nothing tested";
}

TEST_F(AugmentTest, EveryPastedFrameKeepsItsSourcesTime) {
  // The fixtures' clips are 240 fps in 1/600 s ticks: frame steps alternate 5.00 and 3.33 ms, so
  // an odd whole-frame shift would show every other frame of a pasted object 0.83 ms off its
  // time. In every frame that shows it, the sequence's PTS minus the source's is one constant.
  int pastes = 0, odd_steps = 0;
  for (const std::string& split : Splits()) {
    const dataset::SplitReader d(delta_, split), src(source_, split);
    for (const std::string& id : d.ids()) {
      const std::vector<double> pts = d.Pts(id);
      for (size_t i = 1; i + 1 < pts.size(); ++i)
        odd_steps += std::abs((pts[i + 1] - pts[i]) - (pts[i] - pts[i - 1])) > 1e-4;
      const json draws = json::parse(d.Attrs(id)["paste_draws"].get<std::string>());
      for (const json& p : draws["pastes"]) {
        ++pastes;
        const std::string from = p["source"];
        const std::vector<double> sp = src.Pts(from);
        const int shift = p["shift_frames"];
        double least = 1e9, most = -1e9;
        for (const auto& [k, m] : src.Masks(from, 0, static_cast<int>(sp.size()) - 1)) {
          const int to = k + shift;
          if (cv::countNonZero(m) == 0 || to < 0 || to >= static_cast<int>(pts.size())) continue;
          least = std::min(least, pts[static_cast<size_t>(to)] - sp[static_cast<size_t>(k)]);
          most = std::max(most, pts[static_cast<size_t>(to)] - sp[static_cast<size_t>(k)]);
        }
        EXPECT_LE(most - least, 5e-5) << id << " from " << from << " shifted " << shift;
        for (const json& s : p["shift_s"]) EXPECT_NEAR(s.get<double>(), least, 5e-5) << id;
      }
    }
  }
  EXPECT_GT(pastes, 8);
  EXPECT_GT(odd_steps, 100) << "the fixtures' frame steps alternate";
}

TEST_F(AugmentTest, TheSameSeedGivesTheSameBytesAndTheCardSaysWhatWasDone) {
  // Twice to one folder (the second run replaces the first: a previous avd-augment output).
  const fs::path once = Run("again", Store::kDelta);
  std::map<std::string, std::string> first;
  for (const char* f : {"train.h5", "val.h5", "test.h5"}) first[f] = Sha256File(once / f);
  const fs::path again = Run("again", Store::kDelta);
  for (const char* f : {"train.h5", "val.h5", "test.h5"})
    EXPECT_EQ(Sha256File(again / f), first[f]) << f;
  const json card = json::parse(ReadFile(delta_ / "dataset.json"));
  EXPECT_EQ(card["tool"]["name"], "avd-augment");
  const json& aug = card["augment"];
  EXPECT_EQ(aug["seed"], 3);
  EXPECT_EQ(aug["store"], "delta");
  EXPECT_EQ(aug["source_dataset_sha256"], Sha256File(source_ / "dataset.json"));
  int total = 0, in_hist = 0;
  for (const auto& [split, n] : aug["sequences"].items()) total += n.get<int>();
  for (const auto& [k, n] : aug["events_histogram"].items()) in_hist += n.get<int>();
  EXPECT_EQ(total, 8);
  EXPECT_EQ(in_hist, 8);
  // A delta is a few percent of the frames it stands for.
  uintmax_t delta_bytes = 0, full_bytes = 0;
  for (const char* f : {"train.h5", "val.h5", "test.h5"}) {
    delta_bytes += fs::file_size(delta_ / f);
    full_bytes += fs::file_size(full_ / f);
  }
  EXPECT_LT(delta_bytes * 10, full_bytes);
}

TEST_F(AugmentTest, ShardsMergeToTheBytesOfOneRun) {
  auto options = [](const fs::path& out) {
    AugmentOptions o = Options(out, Store::kDelta);
    o.count = 5;
    return o;
  };
  const fs::path whole = Augment(options(*dir_ / "whole")).out;
  std::vector<fs::path> shards;
  for (int k = 1; k <= 2; ++k) {
    AugmentOptions o = options(*dir_ / ("shard" + std::to_string(k)));
    o.shard_index = k;
    o.shard_count = 2;
    shards.push_back(Augment(o).out);
  }
  EXPECT_THROW(MergeAugmentShards({shards[0]}, *dir_ / "merged", false), Error);  // 2/2 missing
  const fs::path merged = MergeAugmentShards({shards[1], shards[0]}, *dir_ / "merged", false).out;
  for (const char* f : {"dataset.json", "train.h5", "val.h5", "test.h5"})
    EXPECT_EQ(Sha256File(merged / f), Sha256File(whole / f)) << f;
}

TEST_F(AugmentTest, AChangedBaseIsRefusedOnRead) {
  const fs::path copy = *dir_ / "copy";
  fs::create_directories(copy);
  for (const char* f : {"dataset.json", "train.h5", "val.h5", "test.h5"})
    fs::copy_file(source_ / f, copy / f);
  AugmentOptions o = Options(*dir_ / "of-copy", Store::kDelta);
  o.dataset = copy;
  o.count = 2;
  const fs::path out = Augment(o).out;
  const dataset::SplitReader before(out, "train");
  ASSERT_FALSE(before.ids().empty());
  EXPECT_NO_THROW(before.Read(before.ids()[0], false, false));
  // The base file is no longer what was augmented: every read of a delta over it is refused.
  fs::copy_file(source_ / "val.h5", copy / "train.h5", fs::copy_options::overwrite_existing);
  const dataset::SplitReader after(out, "train");
  EXPECT_THROW(after.Read(after.ids()[0]), Error);
}

}  // namespace
}  // namespace avd::augment
