// avd-augment pairs on the augmented fixture (augment20-delta): every label checked against truth.
#include "libavd/augment/pairs.h"

#include <gtest/gtest.h>

#include <map>
#include <nlohmann/json.hpp>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/reader.h"
#include "support/test_support.h"

namespace avd::augment {
namespace {
namespace fs = std::filesystem;
namespace h5 = dataset::h5;

struct Pair {
  std::string split, sequence, audio_sequence, kind;
  int frame0, frame_step, onset_offset, event, mask_label;
  int64_t audio_start;
  int label;
};

// The /pairs table through a compound type of our own (as any reader would).
std::vector<Pair> ReadPairs(const fs::path& file) {
  struct Raw {
    char split[8], sequence[96], audio_sequence[96], kind[10];
    int32_t frame0, frame_step, onset_offset, event;
    int64_t audio_start;
    uint8_t label, mask_label;
  };
  h5::Handle t(H5Tcreate(H5T_COMPOUND, sizeof(Raw)));
  auto str = [](size_t n) {
    hid_t s = H5Tcopy(H5T_C_S1);
    H5Tset_size(s, n);
    return h5::Handle(s);
  };
  const h5::Handle s8 = str(8), s96 = str(96), s10 = str(10);
  H5Tinsert(t.get(), "split", HOFFSET(Raw, split), s8.get());
  H5Tinsert(t.get(), "sequence", HOFFSET(Raw, sequence), s96.get());
  H5Tinsert(t.get(), "audio_sequence", HOFFSET(Raw, audio_sequence), s96.get());
  H5Tinsert(t.get(), "kind", HOFFSET(Raw, kind), s10.get());
  H5Tinsert(t.get(), "frame0", HOFFSET(Raw, frame0), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "frame_step", HOFFSET(Raw, frame_step), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "onset_offset", HOFFSET(Raw, onset_offset), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "event", HOFFSET(Raw, event), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "audio_start", HOFFSET(Raw, audio_start), H5T_NATIVE_INT64);
  H5Tinsert(t.get(), "label", HOFFSET(Raw, label), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "mask_label", HOFFSET(Raw, mask_label), H5T_NATIVE_UINT8);
  h5::Handle f = h5::OpenFile(file);
  h5::Handle d = h5::OpenDataset(f.get(), "pairs");
  std::vector<Raw> raw(h5::Dims(d.get())[0]);
  h5::ReadAll(d.get(), t.get(), raw.data());
  std::vector<Pair> out;
  for (const Raw& r : raw) {
    out.push_back({r.split, r.sequence, r.audio_sequence, r.kind, r.frame0, r.frame_step,
                   r.onset_offset, r.event, r.mask_label, r.audio_start, r.label});
  }
  return out;
}

class PairsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dataset_ = test::FixturePath("augment20-delta");
    ASSERT_TRUE(!dataset_.empty() && fs::exists(dataset_ / "dataset.json"))
        << "needs the CTest fixture augment20 (run through ctest)";
    dir_ = new test::TempDir;
  }
  static void TearDownTestSuite() { delete dir_; }
  static PairsOptions Options(const std::string& name) {
    PairsOptions o;
    o.dataset = dataset_;
    o.out = *dir_ / name;
    o.progress = false;
    return o;
  }
  static inline test::TempDir* dir_ = nullptr;
  static inline fs::path dataset_;
};

TEST_F(PairsTest, LabelsHoldAgainstTruthAndTheGuardBandIsKept) {
  const PairsReport rep = MakePairs(Options("p"));
  const std::vector<Pair> pairs = ReadPairs(rep.out / "pairs.h5");
  ASSERT_EQ(static_cast<int64_t>(pairs.size()), rep.pairs);
  std::map<std::string, std::unique_ptr<dataset::SplitReader>> rd;
  std::map<std::string, std::vector<dataset::EventRecord>> events;
  for (const char* s : {"train", "val", "test"}) {
    rd[s] = std::make_unique<dataset::SplitReader>(dataset_, s);
    for (const auto& e : rd[s]->Events()) events[e.sequence].push_back(e);
  }
  std::map<std::string, int> kinds;
  const int64_t w = 3200, guard = 240, impact = 1440;  // 66.7, 5 and 30 ms at 48 kHz
  for (const Pair& p : pairs) {
    ++kinds[p.kind];
    const dataset::SplitReader& r = *rd.at(p.split);
    const nlohmann::json a = r.Attrs(p.audio_sequence);
    const double t0 = a["audio_t0_s"], rate = a["audio_rate"];
    bool own_onset = false, any_impact = false;
    for (const auto& e : events[p.audio_sequence]) {
      const int64_t n = std::llround((e.t_audio_s - t0) * rate);
      if (p.audio_start < n + impact + guard && n - guard < p.audio_start + w) any_impact = true;
      if (p.audio_sequence == p.sequence && e.event == p.event &&
          n - p.audio_start == p.onset_offset)
        own_onset = true;
    }
    if (p.label == 1) {
      EXPECT_EQ(p.kind, "positive");
      EXPECT_TRUE(own_onset) << p.sequence << " event " << p.event;
      EXPECT_GE(p.onset_offset, 0);
      EXPECT_LT(p.onset_offset, w);
    } else {
      EXPECT_EQ(p.onset_offset, -1);
      EXPECT_FALSE(any_impact) << p.kind << " " << p.audio_sequence << " at " << p.audio_start;
    }
    EXPECT_EQ(p.kind == "easy", p.audio_sequence != p.sequence) << p.kind;
    // The 20 frames end at the last frame shown at the window's start (positives and the
    // negatives cut from the same sequence).
    if (p.kind != "easy") {
      const std::vector<double> pts = r.Pts(p.sequence);
      const double tw = t0 + p.audio_start / rate;
      const int last = p.frame0 + 19 * p.frame_step;
      EXPECT_LE(pts.at(size_t(last)), tw);
      if (size_t(last) + 1 < pts.size()) {
        EXPECT_GT(pts[size_t(last) + 1], tw);
      }
    }
  }
  EXPECT_GT(kinds["positive"], 100);
  EXPECT_GT(kinds["hard"], 50);
  EXPECT_GT(kinds["silent"] + kinds["easy"], 50);
  // The same options, the same bytes.
  const PairsReport again = MakePairs(Options("p"));
  EXPECT_EQ(again.pairs, rep.pairs);
  const std::string h = Sha256File(rep.out / "pairs.h5");
  EXPECT_EQ(Sha256File(MakePairs(Options("p")).out / "pairs.h5"), h);
}

TEST_F(PairsTest, MaterializedArraysAreTheDatasetsOwnPixelsAndSamples) {
  PairsOptions o = Options("m");
  o.per_sequence = 2;
  o.materialize = true;
  const PairsReport rep = MakePairs(o);
  const std::vector<Pair> pairs = ReadPairs(rep.out / "pairs.h5");
  h5::Handle f = h5::OpenFile(rep.out / "pairs.h5");
  h5::Handle frames = h5::OpenDataset(f.get(), "frames"), masks = h5::OpenDataset(f.get(), "masks"),
             audio = h5::OpenDataset(f.get(), "audio");
  const auto fd = h5::Dims(frames.get());
  ASSERT_EQ(fd.size(), 5u);
  ASSERT_EQ(fd[0], pairs.size());
  for (size_t i = 0; i < pairs.size(); i += 7) {
    const Pair& p = pairs[i];
    const dataset::SplitReader r(dataset_, p.split);
    const dataset::SequenceData s = r.Read(p.sequence);
    std::vector<uint8_t> fb(fd[1] * fd[2] * fd[3] * 3), mb(fd[1] * fd[2] * fd[3]);
    std::vector<float> ab(3200);
    h5::ReadRows(frames.get(), H5T_NATIVE_UINT8, i, 1, fb.data());
    h5::ReadRows(masks.get(), H5T_NATIVE_UINT8, i, 1, mb.data());
    h5::ReadRows(audio.get(), H5T_NATIVE_FLOAT, i, 1, ab.data());
    for (int k = 0; k < 20; k += 19) {
      const cv::Mat want = s.frames_rgb.at(size_t(p.frame0 + k * p.frame_step));
      EXPECT_EQ(std::memcmp(fb.data() + size_t(k) * want.total() * 3, want.data, want.total() * 3),
                0)
          << i;
      const cv::Mat m = s.masks.at(size_t(p.frame0 + k * p.frame_step)) == p.mask_label;
      for (size_t q = 0; q < m.total(); ++q)
        ASSERT_EQ(mb[size_t(k) * m.total() + q], m.data[q] ? 1 : 0) << i;
    }
    const std::vector<float> src = r.Read(p.audio_sequence, false, false).audio;
    EXPECT_TRUE(std::equal(ab.begin(), ab.end(), src.begin() + p.audio_start)) << i;
  }
}

// --shard K/N + merge: the unsharded run's bytes (pairs.h5 and pairs.json), with the cut arrays
// too; a partial set is refused naming what is missing.
TEST_F(PairsTest, ShardsMergeIntoTheUnshardedRunsBytes) {
  for (const bool materialize : {false, true}) {
    SCOPED_TRACE(materialize ? "materialized" : "index only");
    const std::string tag = materialize ? "m" : "i";
    PairsOptions whole = Options("whole-" + tag);
    whole.per_sequence = materialize ? 3 : 40;
    whole.materialize = materialize;
    const PairsReport want = MakePairs(whole);
    std::vector<fs::path> shards;
    int64_t rows = 0;
    for (int k = 1; k <= 3; ++k) {
      PairsOptions o = whole;
      o.out = *dir_ / StrCat("shard-", tag, k);
      o.shard_index = k;
      o.shard_count = 3;
      const PairsReport r = MakePairs(o);
      EXPECT_TRUE(r.shard);
      EXPECT_GT(r.pairs, 0);
      EXPECT_LT(r.pairs, want.pairs);
      rows += r.pairs;
      shards.push_back(r.out);
    }
    EXPECT_EQ(rows, want.pairs);
    // Out of order: the merge puts the rows back in the run's order.
    const PairsReport got =
        MergePairsShards({shards[2], shards[0], shards[1]}, *dir_ / ("merged-" + tag), false);
    EXPECT_EQ(got.pairs, want.pairs);
    EXPECT_EQ(got.counts, want.counts);
    EXPECT_EQ(Sha256File(got.out / "pairs.h5"), Sha256File(want.out / "pairs.h5"));
    EXPECT_EQ(ReadFile(got.out / "pairs.json"), ReadFile(want.out / "pairs.json"));
  }
  try {
    MergePairsShards({*dir_ / "shard-i1", *dir_ / "shard-i3"}, *dir_ / "partial", false);
    ADD_FAILURE() << "a partial set was merged";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing shard(s) 2/3"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(*dir_ / "partial"));
  try {  // shards of another run (another seed) do not mix
    PairsOptions o = Options("shard-seed");
    o.seed = 9;
    o.shard_index = 2;
    o.shard_count = 3;
    MergePairsShards({*dir_ / "shard-i1", MakePairs(o).out, *dir_ / "shard-i3"}, *dir_ / "mixed",
                     false);
    ADD_FAILURE() << "shards of two runs were merged";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("another run"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace avd::augment
