#include "libavd/augment/pairs.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <functional>
#include <map>
#include <tuple>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/core/progress.h"
#include "libavd/core/shards.h"
#include "libavd/core/splitmix.h"
#include "libavd/core/version.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/reader.h"

namespace fs = std::filesystem;

namespace avd::augment {
using dataset::EventRecord;
using nlohmann::json;
namespace h5 = dataset::h5;
namespace {
constexpr const char* kComponent = "augment.pairs";

// A row of P/pairs.h5:/pairs (docs/augment.md, "Pairs"): strings null-terminated.
struct PairRow {
  char split[8];
  char sequence[96];
  int32_t frame0;
  int32_t frame_step;
  char audio_sequence[96];
  int64_t audio_start;
  uint8_t label;
  char kind[10];
  int32_t onset_offset;
  int32_t event;       // the event whose object the frames' mask shows (index in its sequence)
  uint8_t mask_label;  // that object's value in the sequence's masks
  char material[24];
};

h5::Handle PairRowType() {
  h5::Handle t(H5Tcreate(H5T_COMPOUND, sizeof(PairRow)));
  const h5::Handle s8 = h5::FixedString(8), s96 = h5::FixedString(96), s10 = h5::FixedString(10),
                   s24 = h5::FixedString(24);
  H5Tinsert(t.get(), "split", HOFFSET(PairRow, split), s8.get());
  H5Tinsert(t.get(), "sequence", HOFFSET(PairRow, sequence), s96.get());
  H5Tinsert(t.get(), "frame0", HOFFSET(PairRow, frame0), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "frame_step", HOFFSET(PairRow, frame_step), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "audio_sequence", HOFFSET(PairRow, audio_sequence), s96.get());
  H5Tinsert(t.get(), "audio_start", HOFFSET(PairRow, audio_start), H5T_NATIVE_INT64);
  H5Tinsert(t.get(), "label", HOFFSET(PairRow, label), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "kind", HOFFSET(PairRow, kind), s10.get());
  H5Tinsert(t.get(), "onset_offset", HOFFSET(PairRow, onset_offset), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "event", HOFFSET(PairRow, event), H5T_NATIVE_INT32);
  H5Tinsert(t.get(), "mask_label", HOFFSET(PairRow, mask_label), H5T_NATIVE_UINT8);
  H5Tinsert(t.get(), "material", HOFFSET(PairRow, material), s24.get());
  return t;
}

void Put(char* dst, size_t n, const std::string& s) {
  std::memset(dst, 0, n);
  std::copy_n(s.data(), std::min(n - 1, s.size()), dst);  // dst[n - 1] stays 0
}

class Draws {
 public:
  explicit Draws(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return SplitMix64(&state_); }
  int64_t Int(int64_t lo, int64_t hi) {  // [lo, hi]
    return hi <= lo ? lo : lo + static_cast<int64_t>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }

 private:
  uint64_t state_;
};

// What pairs need of one sequence: no pixel, no sample.
struct SeqInfo {
  std::string id;
  std::vector<double> pts_s;
  double audio_t0_s = 0;
  int rate = 0;
  int64_t samples = 0;
  std::vector<int64_t> onsets;       // every truth impact's onset sample, sorted
  std::vector<EventRecord> visible;  // the events a pair can show: visible and audible truth
};

// Whether [a, a + w) misses every [onset - before, onset + after).
bool Misses(const SeqInfo& q, int64_t a, int64_t w, int64_t before, int64_t after) {
  for (int64_t n : q.onsets) {
    if (a < n + after && n - before < a + w) return false;
  }
  return true;
}

struct Ctx {
  const PairsOptions& o;
  int64_t w = 0, guard = 0, impact = 0, ring = 0, near = 0;
};

// The frames of a pair whose audio window starts at sample `a` of `q`: `frames` frames, `step`
// apart, the last one the last frame shown at the window's start; -1 when they do not fit.
int Frame0(const Ctx& c, const SeqInfo& q, int64_t a) {
  const double t = q.audio_t0_s + static_cast<double>(a) / q.rate;
  const auto it = std::upper_bound(q.pts_s.begin(), q.pts_s.end(), t);
  const int last = static_cast<int>(it - q.pts_s.begin()) - 1;
  const int first = last - (c.o.frames - 1) * c.o.frame_step;
  return last >= 0 && first >= 0 ? first : -1;
}

PairRow Row(const std::string& split, const SeqInfo& q, const EventRecord& e, int frame0,
            const SeqInfo& audio, int64_t a, const char* kind, int32_t onset_offset,
            int frame_step) {
  PairRow r{};
  Put(r.split, sizeof(r.split), split);
  Put(r.sequence, sizeof(r.sequence), q.id);
  r.frame0 = frame0;
  r.frame_step = frame_step;
  Put(r.audio_sequence, sizeof(r.audio_sequence), audio.id);
  r.audio_start = a;
  r.label = onset_offset >= 0 ? 1 : 0;
  Put(r.kind, sizeof(r.kind), kind);
  r.onset_offset = onset_offset;
  r.event = e.event;
  r.mask_label = static_cast<uint8_t>(e.mask_label);
  Put(r.material, sizeof(r.material), e.material);
  return r;
}

int64_t Onset(const SeqInfo& q, const EventRecord& e) {
  return std::llround((e.t_audio_s - q.audio_t0_s) * q.rate);
}

// A window of `q` with no impact near it (silent), or -1 after many draws.
int64_t SilentWindow(const Ctx& c, const SeqInfo& q, Draws& d) {
  for (int tries = 0; tries < 64; ++tries) {
    const int64_t a = d.Int(0, q.samples - c.w);
    if (Misses(q, a, c.w, c.guard, c.ring) && Frame0(c, q, a) >= 0) return a;
  }
  return -1;
}

// The pairs of sequence `i` of a split, drawn from its own stream.
void SequencePairs(const Ctx& c, const std::string& split, const std::vector<SeqInfo>& seqs,
                   size_t i, uint64_t seed, std::vector<PairRow>* out) {
  const SeqInfo& q = seqs[i];
  if (q.visible.empty() || q.samples < c.w) return;
  Draws d(seed);
  const PairsOptions& o = c.o;
  const int positives = static_cast<int>(std::lround(o.per_sequence / (1.0 + o.neg_ratio)));
  const int negatives = o.per_sequence - positives;
  const int hard = static_cast<int>(std::lround(negatives * o.hard_share));
  const int easy = (negatives - hard + 1) / 2;
  const int silent = negatives - hard - easy;
  auto event = [&](int j) -> const EventRecord& { return q.visible[size_t(j) % q.visible.size()]; };
  for (int j = 0; j < positives; ++j) {
    const EventRecord& e = event(j);
    for (int tries = 0; tries < 32; ++tries) {
      const int64_t off = d.Int(c.guard, c.w - 1 - c.guard), a = Onset(q, e) - off;
      const int f0 = a >= 0 && a + c.w <= q.samples ? Frame0(c, q, a) : -1;
      if (f0 < 0) continue;
      out->push_back(
          Row(split, q, e, f0, q, a, "positive", static_cast<int32_t>(off), o.frame_step));
      break;
    }
  }
  for (int j = 0; j < hard; ++j) {
    const EventRecord& e = event(j);
    for (int tries = 0; tries < 64; ++tries) {
      const int64_t a = Onset(q, e) - c.w / 2 + d.Int(-c.near, c.near);
      if (a < 0 || a + c.w > q.samples || !Misses(q, a, c.w, c.guard, c.impact + c.guard)) continue;
      const int f0 = Frame0(c, q, a);
      if (f0 < 0) continue;
      out->push_back(Row(split, q, e, f0, q, a, "hard", -1, o.frame_step));
      break;
    }
  }
  int silent_made = 0;
  for (int j = 0; j < silent; ++j) {
    const int64_t a = SilentWindow(c, q, d);
    if (a < 0) continue;
    out->push_back(Row(split, q, event(j), Frame0(c, q, a), q, a, "silent", -1, o.frame_step));
    ++silent_made;
  }
  // Easy: this sequence's frames at one of its contacts, another sequence's silent audio (one
  // for each silent window this sequence could not give, too).
  for (int j = 0; j < easy + (silent - silent_made) && seqs.size() > 1; ++j) {
    const EventRecord& e = event(j);
    const size_t k =
        (i + 1 + static_cast<size_t>(d.Int(0, int64_t(seqs.size()) - 2))) % seqs.size();
    const SeqInfo& other = seqs[k];
    if (other.samples < c.w) continue;
    const int64_t a = SilentWindow(c, other, d);
    const int f0 = Frame0(c, q, Onset(q, e) - d.Int(c.guard, c.w - 1 - c.guard));
    if (a < 0 || f0 < 0) continue;
    out->push_back(Row(split, q, e, f0, other, a, "easy", -1, o.frame_step));
  }
}

std::vector<SeqInfo> LoadInfos(const dataset::SplitReader& rd) {
  std::map<std::string, std::vector<EventRecord>> by_seq;
  for (const EventRecord& e : rd.Events()) {
    if (e.truth) by_seq[e.sequence].push_back(e);
  }
  std::vector<SeqInfo> out;
  for (const std::string& id : rd.ids()) {
    SeqInfo q;
    q.id = id;
    const json a = rd.Attrs(id);
    q.pts_s = rd.Pts(id);
    q.audio_t0_s = a.value("audio_t0_s", 0.0);
    q.rate = a.value("audio_rate", 0);
    q.samples = a.value("audio_samples", int64_t{0});
    if (q.rate <= 0 || q.samples <= 0) {
      const dataset::SequenceData s = rd.Read(id, false, false);
      q.rate = s.audio_rate;
      q.samples = static_cast<int64_t>(s.audio.size());
    }
    for (const EventRecord& e : by_seq[id]) {
      q.onsets.push_back(Onset(q, e));
      if (e.visible && e.audible && e.frame_e >= 0) q.visible.push_back(e);
    }
    std::sort(q.onsets.begin(), q.onsets.end());
    out.push_back(std::move(q));
  }
  return out;
}

uint64_t SeedOf(uint64_t seed, const std::string& split, size_t index) {
  const uint64_t code = split == "train" ? 11 : split == "val" ? 12 : 13;
  return SplitMix64Of(SplitMix64Of(SplitMix64Of(seed) ^ code) ^ static_cast<uint64_t>(index));
}

std::string Str(const char* s, size_t n) { return std::string(s, strnlen(s, n)); }
}  // namespace

void PairsOptions::Check() const {
  auto usage = [](const std::string& m) { throw Error(kComponent, m, ErrorKind::kUsage); };
  if (dataset.empty()) usage("--dataset is required");
  if (out.empty()) usage("--out is required");
  if (per_sequence < 1 || per_sequence > 100000)
    usage(StrCat("--per-sequence must lie in [1, 100000], not ", per_sequence));
  if (!(neg_ratio >= 0 && neg_ratio <= 1000))
    usage(StrCat("--neg-ratio must lie in [0, 1000], not ", neg_ratio));
  if (!(hard_share >= 0 && hard_share <= 1))
    usage(StrCat("--hard-share must lie in [0, 1], not ", hard_share));
  if (frames < 1 || frames > 1000) usage(StrCat("--frames must lie in [1, 1000], not ", frames));
  if (frame_step < 1 || frame_step > 1000)
    usage(StrCat("--frame-step must lie in [1, 1000], not ", frame_step));
  if (window_samples < 0) usage("window_samples must be 0 (66.7 ms) or more");
  if (shard_count < 0 || shard_index < 0 || (shard_count > 0 && shard_index > shard_count) ||
      (shard_count > 0) != (shard_index > 0))
    usage(StrCat("--shard ", shard_index, "/", shard_count, ": needs 1 <= K <= N"));
  if (!(guard_s >= 0 && impact_s > 0 && ring_s >= impact_s && near_s > 0))
    usage("pairs: guard_s >= 0, impact_s > 0, ring_s >= impact_s and near_s > 0");
}

const OutputKind& PairsOutputKind() {
  static const OutputKind k{"avd-augment", "pairs", "pairs.json", "avd-pairs", "/tool/name"};
  return k;
}

json PairsReport::ToJson() const {
  return {{"out", out.string()},
          {"pairs", pairs},
          {"counts", counts},
          {"seconds", seconds},
          {"shard", shard}};
}

namespace {
// The cut arrays of --materialize: /frames, /masks and /audio, one pair per chunk.
void Materialize(const fs::path& dataset_dir, const std::vector<PairRow>& rows, int64_t w,
                 const PairsOptions& o, hid_t file) {
  std::map<std::string, std::unique_ptr<dataset::SplitReader>> readers;
  auto reader = [&](const std::string& split) -> const dataset::SplitReader& {
    auto& r = readers[split];
    if (!r) r = std::make_unique<dataset::SplitReader>(dataset_dir, split);
    return *r;
  };
  if (rows.empty()) return;
  const json a0 = reader(Str(rows[0].split, 8)).Attrs(Str(rows[0].sequence, 96));
  const hsize_t n = rows.size(), f = static_cast<hsize_t>(o.frames);
  const hsize_t h = a0.value("height", 0), wd = a0.value("width", 0);
  h5::Handle frames =
      h5::CreateChunked(file, "frames", H5T_NATIVE_UINT8, {n, f, h, wd, 3}, {1, f, h, wd, 3}, 1);
  h5::Handle masks =
      h5::CreateChunked(file, "masks", H5T_NATIVE_UINT8, {n, f, h, wd}, {1, f, h, wd}, 1);
  h5::Handle audio =
      h5::CreateChunked(file, "audio", H5T_NATIVE_FLOAT, {n, hsize_t(w)}, {1, hsize_t(w)}, 1);
  Progress progress("avd-augment pairs: materialize", static_cast<int64_t>(n),
                    o.progress && StderrIsTerminal());
  std::vector<uint8_t> fbuf(f * h * wd * 3), mbuf(f * h * wd);
  std::map<std::string, std::vector<float>> audios;
  for (hsize_t i = 0; i < n; ++i) {
    const PairRow& r = rows[i];
    const dataset::SplitReader& rd = reader(Str(r.split, 8));
    const std::string id = Str(r.sequence, 96), aid = Str(r.audio_sequence, 96);
    const int last = r.frame0 + (o.frames - 1) * r.frame_step;
    const auto fr = rd.Frames(id, r.frame0, last);
    const auto mk = rd.Masks(id, r.frame0, last);
    for (int k = 0; k < o.frames; ++k) {
      const int t = r.frame0 + k * r.frame_step;
      const cv::Mat& img = fr.at(t);
      if (img.rows != int(h) || img.cols != int(wd))
        throw Error(kComponent, StrCat(id, ": frames of ", img.cols, "x", img.rows,
                                       "; --materialize needs one size for the whole dataset"));
      std::memcpy(fbuf.data() + size_t(k) * h * wd * 3, img.data, h * wd * 3);
      const auto m = mk.find(t);
      uint8_t* mo = mbuf.data() + size_t(k) * h * wd;
      if (m == mk.end()) {
        std::memset(mo, 0, h * wd);
      } else {
        const cv::Mat one = m->second == r.mask_label;
        for (size_t p = 0; p < h * wd; ++p) mo[p] = one.data[p] ? 1 : 0;
      }
    }
    h5::WriteChunk(frames.get(), {i, 0, 0, 0, 0}, fbuf.data(), fbuf.size(), 1);
    h5::WriteChunk(masks.get(), {i, 0, 0, 0}, mbuf.data(), mbuf.size(), 1);
    auto it = audios.find(aid);
    if (it == audios.end()) {
      if (audios.size() > 64) audios.clear();
      it = audios.emplace(aid, rd.Read(aid, false, false).audio).first;
    }
    h5::WriteChunk(audio.get(), {i, 0}, it->second.data() + r.audio_start,
                   static_cast<size_t>(w) * sizeof(float), 1);
    progress.Advance();
  }
  progress.Finish();
}
}  // namespace

namespace {
// The rows of the run's sequences (a shard's: every N-th sequence over the splits, in order), the
// window they share, and, per sequence cut, its place in the run and its row count.
struct Cut {
  std::vector<PairRow> rows;
  int64_t window = 0;
  json sequences = json::array();  // {"place", "rows"}, in the run's order
};

Cut CutPairs(const PairsOptions& o, const fs::path& dir) {
  Cut cut;
  int place = 0;
  for (const char* split : {"train", "val", "test"}) {
    const dataset::SplitReader rd(dir, split);
    const std::vector<SeqInfo> seqs = LoadInfos(rd);  // every sequence: easy pairs borrow audio
    if (seqs.empty()) continue;                       // an empty split (a 50/0/50 dataset's val)
    for (const SeqInfo& q : seqs) {
      if (q.rate <= 0) continue;
      const int64_t w = o.window_samples > 0 ? o.window_samples : q.rate / 15;  // 66.7 ms
      if (cut.window == 0) cut.window = w;
      if (w != cut.window)
        throw Error(kComponent, StrCat(q.id, ": audio at ", q.rate,
                                       " Hz; pairs need one rate over the dataset"));
    }
    if (cut.window == 0) continue;
    const int rate = seqs.front().rate;
    const Ctx c{o,
                cut.window,
                std::llround(o.guard_s * rate),
                std::llround(o.impact_s * rate),
                std::llround(o.ring_s * rate),
                std::llround(o.near_s * rate)};
    for (size_t i = 0; i < seqs.size(); ++i, ++place) {
      if (o.shard_count > 0 && place % o.shard_count != o.shard_index - 1) continue;
      const size_t before = cut.rows.size();
      SequencePairs(c, split, seqs, i, SeedOf(o.seed, split, i), &cut.rows);
      cut.sequences.push_back({{"place", place}, {"rows", cut.rows.size() - before}});
    }
  }
  return cut;
}

// pairs.json's "options": everything the rows depend on.
json OptionsJson(const PairsOptions& o, int64_t window) {
  return {{"per_sequence", o.per_sequence},
          {"neg_ratio", o.neg_ratio},
          {"hard_share", o.hard_share},
          {"frames", o.frames},
          {"frame_step", o.frame_step},
          {"window_samples", window},
          {"impact_s", o.impact_s},
          {"guard_s", o.guard_s},
          {"ring_s", o.ring_s},
          {"near_s", o.near_s},
          {"seed", o.seed},
          {"materialize", o.materialize}};
}

// Stages `out`, writes pairs.h5 (the table, then what `materialize` adds) and the marker, and
// swaps it in: a failure leaves the previous output as it was, and no stage.
void WritePairsFolder(const fs::path& out, const std::vector<PairRow>& rows, int64_t window,
                      int frames, const std::string& format,
                      const std::function<void(hid_t)>& materialize, const std::string& marker,
                      const json& card) {
  RemoveStaleStages(out);
  const fs::path stage = StagingPath(out);
  std::error_code ec;
  fs::remove_all(stage, ec);
  fs::create_directories(stage);
  try {
    {
      h5::Handle f = h5::CreateFile(stage / "pairs.h5");
      h5::SetAttr(f.get(), "format", format);
      h5::SetAttr(f.get(), "version", int64_t{1});
      h5::SetAttr(f.get(), "window_samples", window);
      h5::SetAttr(f.get(), "frames", static_cast<int64_t>(frames));
      const h5::Handle type = PairRowType();
      h5::WriteTable(f.get(), "pairs", type.get(), rows.size(), rows.data(), 6);
      if (materialize) materialize(f.get());
      h5::FlushFile(f.get(), stage / "pairs.h5");
    }
    WriteFileAtomic(stage / marker, card.dump(2) + "\n");
    SwapDirectoryInto(stage, out);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
}

// pairs.json of `rows` cut from the dataset at `dir` with `options`, written to `out`; fills
// rep->counts.
json PairsCard(const fs::path& dir, const std::string& dataset_sha256, const json& options,
               const std::vector<PairRow>& rows, int skipped, const fs::path& out,
               PairsReport* rep) {
  json materials = json::object();
  for (const PairRow& r : rows) {
    ++rep->counts[Str(r.split, 8)][Str(r.kind, 10)];
    json& m = materials[Str(r.split, 8)][Str(r.material, 24)][r.label ? "positive" : "negative"];
    m = m.is_null() ? 1 : m.get<int64_t>() + 1;
  }
  if (rows.empty())
    throw Error(kComponent, StrCat(dir.string(),
                                   ": no pair could be cut (no sequence has a "
                                   "visible, audible truth event)"));
  return {{"format", "avd-pairs"},
          {"version", 1},
          {"tool", {{"name", "avd-augment"}, {"version", VersionString()}}},
          {"dataset", dir.lexically_relative(out).string()},
          {"dataset_sha256", dataset_sha256},
          {"options", options},
          {"pairs", rows.size()},
          {"counts", rep->counts},
          {"materials", materials},
          {"sequences_without_pairs", skipped}};
}

int Skipped(const json& sequences) {
  int n = 0;
  for (const json& s : sequences) n += s["rows"].get<int64_t>() == 0 ? 1 : 0;
  return n;
}

double Since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

const OutputKind& PairsShardOutputKind() {
  static const OutputKind k{"avd-augment", "pairs shard", "shard.json", "avd-pairs-shard", ""};
  return k;
}

PairsReport MakePairs(const PairsOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.Check();
  const bool sharded = o.shard_count > 0;
  const OutputTarget target(o.out, sharded ? PairsShardOutputKind() : PairsOutputKind(),
                            {o.dataset});
  const fs::path& out = target.path();
  const fs::path dir = fs::absolute(o.dataset).lexically_normal();
  CheckRegularFile(dir / "dataset.json", kComponent);
  const std::string dataset_sha256 = Sha256File(dir / "dataset.json");
  const Cut cut = CutPairs(o, dir);
  std::function<void(hid_t)> materialize;
  if (o.materialize && !cut.rows.empty())
    materialize = [&](hid_t f) { Materialize(dir, cut.rows, cut.window, o, f); };
  PairsReport rep;
  rep.out = out;
  rep.pairs = static_cast<int64_t>(cut.rows.size());
  if (sharded) {
    // A shard folder: its rows (and their cut arrays) and shard.json, joined by MergePairsShards.
    const json run = {{"dataset", dir.string()},
                      {"dataset_sha256", dataset_sha256},
                      {"options", OptionsJson(o, cut.window)}};
    const json shard = {{"format", "avd-pairs-shard"},
                        {"version", 1},
                        {"key", Sha256Hex(run.dump())},
                        {"shard", {o.shard_index, o.shard_count}},
                        {"run", run},
                        {"window_samples", cut.window},
                        {"sequences", cut.sequences}};
    WritePairsFolder(out, cut.rows, cut.window, o.frames, "avd-pairs-shard", materialize,
                     "shard.json", shard);
    for (const PairRow& r : cut.rows) ++rep.counts[Str(r.split, 8)][Str(r.kind, 10)];
    rep.shard = true;
  } else {
    const json card = PairsCard(dir, dataset_sha256, OptionsJson(o, cut.window), cut.rows,
                                Skipped(cut.sequences), out, &rep);
    WritePairsFolder(out, cut.rows, cut.window, o.frames, "avd-pairs", materialize, "pairs.json",
                     card);
  }
  rep.seconds = Since(t0);
  return rep;
}

namespace {
// One shard's rows and where each of its sequences' rows start.
struct ShardRows {
  fs::path file;
  std::vector<PairRow> rows;
};

ShardRows ReadShardRows(const json& doc) {
  ShardRows s;
  s.file = fs::path(doc["dir"].get<std::string>()) / "pairs.h5";
  CheckRegularFile(s.file, kComponent);
  const h5::Handle f = h5::OpenFile(s.file);
  const h5::Handle d = h5::OpenDataset(f.get(), "pairs");
  s.rows.resize(h5::Dims(d.get())[0]);
  const h5::Handle type = PairRowType();
  h5::ReadAll(d.get(), type.get(), s.rows.data());
  int64_t listed = 0;
  for (const json& q : doc["sequences"]) listed += q["rows"].get<int64_t>();
  if (listed != static_cast<int64_t>(s.rows.size()))
    throw Error(kComponent, StrCat(s.file.string(), ": ", s.rows.size(), " pairs where shard.json",
                                   " lists ", listed, "; run that shard again"));
  return s;
}

// The merged run's cut arrays: each pair's chunks copied as stored from its shard's file.
void CopyMaterialized(const std::vector<ShardRows>& shards,
                      const std::vector<std::pair<size_t, hsize_t>>& from, int64_t window,
                      hid_t file, bool progress_on) {
  std::vector<h5::Handle> files;
  std::vector<std::array<h5::Handle, 3>> src(shards.size());
  std::vector<hsize_t> dims;
  for (size_t i = 0; i < shards.size(); ++i) {
    files.push_back(h5::OpenFile(shards[i].file));
    if (shards[i].rows.empty()) continue;
    src[i] = {h5::OpenDataset(files.back().get(), "frames"),
              h5::OpenDataset(files.back().get(), "masks"),
              h5::OpenDataset(files.back().get(), "audio")};
    const std::vector<hsize_t> d = h5::Dims(src[i][0].get());
    if (!dims.empty() && !std::equal(d.begin() + 1, d.end(), dims.begin() + 1, dims.end()))
      throw Error(kComponent, StrCat(shards[i].file.string(), ": frames of another size than ",
                                     "the other shards'; --materialize needs one size"));
    dims = d;
  }
  const hsize_t n = from.size(), f = dims[1], h = dims[2], wd = dims[3];
  std::array<h5::Handle, 3> dst = {
      h5::CreateChunked(file, "frames", H5T_NATIVE_UINT8, {n, f, h, wd, 3}, {1, f, h, wd, 3}, 1),
      h5::CreateChunked(file, "masks", H5T_NATIVE_UINT8, {n, f, h, wd}, {1, f, h, wd}, 1),
      h5::CreateChunked(file, "audio", H5T_NATIVE_FLOAT, {n, hsize_t(window)}, {1, hsize_t(window)},
                        1)};
  Progress progress("avd-augment pairs merge: materialized", static_cast<int64_t>(n),
                    progress_on && StderrIsTerminal());
  for (hsize_t i = 0; i < n; ++i) {
    const auto& [s, j] = from[i];
    h5::CopyChunk(src[s][0].get(), {j, 0, 0, 0, 0}, dst[0].get(), {i, 0, 0, 0, 0});
    h5::CopyChunk(src[s][1].get(), {j, 0, 0, 0}, dst[1].get(), {i, 0, 0, 0});
    h5::CopyChunk(src[s][2].get(), {j, 0}, dst[2].get(), {i, 0});
    progress.Advance();
  }
  progress.Finish();
}
}  // namespace

PairsReport MergePairsShards(const std::vector<fs::path>& shards, const fs::path& out_in,
                             bool progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<json> docs = ReadShardSet(
      shards,
      {"avd-augment pairs", "avd-pairs-shard", 1, "key", "other dataset, options or seed", ""},
      kComponent);
  const json& run = docs.front()["run"];
  const fs::path dir = run["dataset"].get<std::string>();
  std::vector<fs::path> inputs = shards;
  inputs.push_back(dir);
  const OutputTarget target(out_in, PairsOutputKind(), inputs);
  CheckRegularFile(dir / "dataset.json", kComponent);
  if (Sha256File(dir / "dataset.json") != run["dataset_sha256"].get<std::string>())
    throw Error(kComponent, StrCat(dir.string(), ": the dataset changed since the shards were ",
                                   "cut (dataset.json's SHA-256 differs); cut them again"));
  // Every sequence's rows by its place in the run: (shard, first row, rows).
  std::vector<ShardRows> rows;
  std::map<int, std::tuple<size_t, int64_t, int64_t>> by_place;
  json sequences = json::array();
  for (size_t i = 0; i < docs.size(); ++i) {
    rows.push_back(ReadShardRows(docs[i]));
    int64_t first = 0;
    for (const json& q : docs[i]["sequences"]) {
      const int64_t n = q["rows"].get<int64_t>();
      if (!by_place.emplace(q["place"].get<int>(), std::make_tuple(i, first, n)).second)
        throw Error(kComponent, StrCat(docs[i]["dir"].get<std::string>(), ": sequence place ",
                                       q["place"].get<int>(), " is in two shards"));
      first += n;
      sequences.push_back(q);
    }
  }
  std::vector<PairRow> merged;
  std::vector<std::pair<size_t, hsize_t>> from;
  for (const auto& [place, where] : by_place) {
    const auto& [s, first, n] = where;
    for (int64_t j = first; j < first + n; ++j) {
      merged.push_back(rows[s].rows[size_t(j)]);
      from.emplace_back(s, hsize_t(j));
    }
  }
  const json& options = run["options"];
  const int64_t window = options["window_samples"].get<int64_t>();
  PairsReport rep;
  const json card = PairsCard(dir, run["dataset_sha256"].get<std::string>(), options, merged,
                              Skipped(sequences), target.path(), &rep);
  std::function<void(hid_t)> materialize;
  if (options["materialize"].get<bool>())
    materialize = [&](hid_t f) { CopyMaterialized(rows, from, window, f, progress); };
  WritePairsFolder(target.path(), merged, window, options["frames"].get<int>(), "avd-pairs",
                   materialize, "pairs.json", card);
  rep.out = target.path();
  rep.pairs = static_cast<int64_t>(merged.size());
  rep.seconds = Since(t0);
  return rep;
}

}  // namespace avd::augment
