#include "libavd/augment/augment.h"

#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <opencv2/imgproc.hpp>

#include "libavd/augment/paste.h"
#include "libavd/augment/plan.h"
#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/parallel.h"
#include "libavd/core/paths.h"
#include "libavd/core/progress.h"
#include "libavd/core/shards.h"
#include "libavd/core/version.h"
#include "libavd/dataset/assembler.h"
#include "libavd/dataset/delta.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/sequence_writer.h"

namespace fs = std::filesystem;

namespace avd::augment {
using dataset::Delta;
using dataset::EventRecord;
using nlohmann::json;
namespace {
constexpr const char* kComponent = "augment";

// One augmented sequence in memory: its delta over the base and its labels.
struct Made {
  Delta delta;
  std::vector<EventRecord> events;
  int dropped = 0;
};

// The pasted object of plan `p` (label `label`), its sounds and its events.
void PasteOne(const SourceSplit& sp, const SequencePlan& plan, const PastePlan& p, int label,
              const AugmentOptions& o, Made* m) {
  const SourceSeq& b = sp.seqs[plan.base];
  const SourceSeq& s = sp.seqs[p.source];
  const int last = static_cast<int>(s.pts_s.size()) - 1;
  const auto masks = sp.reader->Masks(s.id, 0, last);
  int first_px = last + 1, last_px = -1;
  for (const auto& [i, mk] : masks) {
    if (cv::countNonZero(mk) == 0) continue;
    first_px = std::min(first_px, i);
    last_px = std::max(last_px, i);
  }
  const auto frames = sp.reader->Frames(s.id, first_px, last_px);
  dataset::PastedObject obj =
      CutObject(frames, masks, p.where, static_cast<int>(b.pts_s.size()), o.feather_px, label);
  obj.attrs = {{"source", s.id},
               {"shift_frames", p.where.shift_frames},
               {"dx_px", p.where.offset_px.x},
               {"dy_px", p.where.offset_px.y},
               {"scale", p.where.scale},
               {"range_ratio", p.range_ratio}};
  m->delta.objects.push_back(std::move(obj));
  const std::vector<float> audio = sp.reader->Read(s.id, false, false).audio;
  for (size_t i = 0; i < s.events.size(); ++i) {
    const EventRecord& e = s.events[i];
    auto onset_of = [&](const EventRecord& x) {
      return std::llround((x.t_audio_s - s.audio_t0_s) * s.audio_rate);
    };
    const int64_t fade =
        std::llround(o.FadeIn(s.events[i + 1 < s.events.size() ? i + 1 : i].truth) * s.audio_rate);
    const int64_t limit = i + 1 < s.events.size() ? onset_of(s.events[i + 1]) - fade
                                                  : static_cast<int64_t>(audio.size());
    const SoundCut cut = CutImpactSound(audio, onset_of(e), limit, s.audio_rate, o.FadeIn(e.truth),
                                        o.fade_out_s, o.min_sound_s, o.max_sound_s, o.decay_ratio);
    // Where the cut's first sample lands on the sequence's audio clock, in samples.
    const double t_first = s.audio_t0_s + static_cast<double>(cut.first) / s.audio_rate;
    const double position = (t_first + p.shift_s[i] + p.delay_s[i] - b.audio_t0_s) * b.audio_rate;
    dataset::PastedSound snd = PlaceSound(cut, position, b.audio_samples);
    snd.gain = 1.0 / p.range_ratio;  // 1/r (air absorption over the change is left out)
    snd.attrs = {
        {"source", s.id}, {"event", e.event}, {"shift_s", p.shift_s[i]}, {"delay_s", p.delay_s[i]}};
    m->delta.sounds.push_back(std::move(snd));
    EventRecord x = e;
    x.t_video_s += p.shift_s[i];
    x.t_audio_s += p.shift_s[i] + p.delay_s[i];
    x.range_m *= p.range_ratio;
    x.depth_m *= p.range_ratio;
    if (o.base_air) x.temperature_c = b.attrs.value("temperature_c", x.temperature_c);
    x.snr_db -= 20 * std::log10(p.range_ratio);
    x.frame_e += p.where.shift_frames;
    x.frame_s += p.where.shift_frames;
    x.mask_label = label;
    m->events.push_back(x);
  }
}

// Labels after occlusion: each event's box from the composed mask at its contact frame; an
// object covered down to too little is dropped (docs/augment.md, "Occlusion").
void Occlude(const dataset::SplitReader& rd, const std::string& base, const AugmentOptions& o,
             Made* m) {
  std::vector<EventRecord> kept;
  for (EventRecord& e : m->events) {
    const auto masks = rd.Masks(base, e.frame_e, e.frame_e);  // only the contact frame's
    if (masks.empty()) {
      kept.push_back(e);
      continue;
    }
    const cv::Mat& bm = masks.begin()->second;
    cv::Mat own;
    if (e.mask_label == 1) {
      own = bm == 1;
    } else {
      Delta alone;
      alone.objects.push_back(m->delta.objects[static_cast<size_t>(e.mask_label - 2)]);
      cv::Mat z = cv::Mat::zeros(bm.size(), CV_8U);
      dataset::ComposeMask(alone, e.frame_e, &z);
      own = z == e.mask_label;
    }
    cv::Mat composed = bm.clone();
    dataset::ComposeMask(m->delta, e.frame_e, &composed);
    const cv::Mat left = composed == e.mask_label;
    const int had = cv::countNonZero(own), has = cv::countNonZero(left);
    if (has < had && (has < o.min_visible_px || has < o.min_visible_share * had)) {
      ++m->dropped;
      continue;
    }
    if (has > 0) e.bbox = cv::boundingRect(left);
    kept.push_back(e);
  }
  m->events = std::move(kept);
}

// The audio mix kept under full scale: scaled down (the scale recorded), never clipped.
void KeepUnderFullScale(const std::vector<float>& base_audio, Delta* d) {
  std::vector<float> mix = base_audio;
  d->audio_scale = 1;
  dataset::ComposeAudio(*d, &mix);
  float peak = 0;
  for (float v : mix) peak = std::max(peak, std::abs(v));
  if (peak > 1.0f) d->audio_scale = 0.999 / peak;
}

// The attributes of the new sequence: the base's, with what makes it augmented.
json SequenceAttrs(const SourceSplit& sp, const SequencePlan& plan, const Made& m,
                   const AugmentOptions& o, const std::string& base_sha) {
  json a = sp.seqs[plan.base].attrs;
  json sources = json::array();
  for (const PastePlan& p : plan.pastes) sources.push_back(sp.seqs[p.source].id);
  a["id"] = plan.id;
  a["augmented"] = 1;
  a["store"] = StoreName(o.store);
  a["base_sequence"] = sp.seqs[plan.base].id;
  a["base_sha256"] = base_sha;
  a["paste_sources"] = sources.dump();
  a["paste_draws"] = plan.Draws(sp).dump();
  a["augment_seed"] = static_cast<int64_t>(o.seed);
  a["has_masks"] = 1;
  a["audio_scale"] = m.delta.audio_scale;
  a["truth"] = 1;
  // The pasted objects keep the size they had in their sources' frames (other ranges, other
  // zooms): the base's intrinsics would give them a wrong range prior (pipeline
  // object_size_*), so an augmented sequence carries none.
  for (const char* k : {"camera_fx_px", "camera_fy_px", "camera_cx_px", "camera_cy_px"}) a.erase(k);
  return a;
}

// Writes the entry file of one augmented sequence: its delta, or the composed sequence whole.
void WriteEntry(const SourceSplit& sp, const SequencePlan& plan, const Made& m,
                const AugmentOptions& o, const fs::path& path) {
  dataset::h5::Handle f = dataset::h5::CreateFile(path);
  const SourceSeq& b = sp.seqs[plan.base];
  if (o.store == Store::kDelta) {
    dataset::h5::WriteSmall(f.get(), "video_pts", H5T_NATIVE_DOUBLE, {b.pts_s.size()},
                            b.pts_s.data());
    dataset::WriteDelta(f.get(), m.delta, o.delta_level);
  } else {
    dataset::SequenceData s = sp.reader->Read(b.id, true, true);
    dataset::ComposeAll(m.delta, &s.frames_rgb, &s.masks, &s.audio);
    dataset::WriteSequenceMedia(f.get(), s, o.compression_level);
  }
  dataset::h5::FlushFile(f.get(), path);
}

// The source dataset: its card, its files' hashes, its usable sequences.
struct Source {
  fs::path dir;
  json card;
  std::string card_sha256;
  json files = json::array();  // dataset.json and the split files: name, sha256, bytes
  std::vector<std::unique_ptr<SourceSplit>> splits;
  std::mutex mu;
  std::map<std::string, std::string> base_sha;  // split/id -> content hash
  std::string BaseSha(const SourceSplit& sp, const std::string& id) {
    {
      std::lock_guard<std::mutex> lock(mu);
      auto it = base_sha.find(sp.name + "/" + id);
      if (it != base_sha.end()) return it->second;
    }
    std::string h = sp.reader->ContentSha256(id);
    std::lock_guard<std::mutex> lock(mu);
    base_sha[sp.name + "/" + id] = h;
    return h;
  }
};

void LoadSource(const fs::path& dataset, Source* src) {
  src->dir = fs::absolute(dataset).lexically_normal();
  const fs::path card_path = src->dir / "dataset.json";
  CheckRegularFile(card_path, kComponent);
  src->card = avd::json::ParseFile(card_path);
  src->card_sha256 = Sha256File(card_path);
  for (const char* f : {"dataset.json", "train.h5", "val.h5", "test.h5"}) {
    const fs::path p = src->dir / f;
    src->files.push_back(
        {{"name", f},
         {"sha256", std::string(f) == "dataset.json" ? src->card_sha256 : Sha256File(p)},
         {"bytes", fs::file_size(p)}});
  }
  for (const char* name : {"train", "val", "test"})
    src->splits.push_back(std::make_unique<SourceSplit>(LoadSourceSplit(src->dir, name)));
}

// What the card and a merge need beyond the sequences: what the run was made from and with.
json RunInfo(const Source& src, const AugmentOptions& o, int without_masks) {
  return {{"source_dir", src.dir.string()},
          {"source_card", src.card},
          {"source_card_sha256", src.card_sha256},
          {"source_files", src.files},
          {"source_without_masks", without_masks},
          {"config", AugmentConfigJson(o)},
          {"seed", o.seed},
          {"count", o.count},
          {"store", StoreName(o.store)}};
}

struct Tally {
  std::map<std::string, int> sequences;
  int events = 0, dropped = 0;
  std::map<int, int> histogram;
};

// One sequence into the split files; its base_file is relative to the output folder.
void AddSequence(dataset::SplitAssembler& assembler, json meta, const fs::path& entry,
                 const json& run, const fs::path& out, Tally* tally) {
  const std::string split = meta["split"];
  meta["attrs"]["base_file"] = (fs::path(run["source_dir"].get<std::string>()) / (split + ".h5"))
                                   .lexically_relative(out)
                                   .string();
  assembler.Add(meta, entry);
  const int n = static_cast<int>(meta["events"].size());
  tally->sequences[split] += 1;
  tally->events += n;
  tally->histogram[n] += 1;
  tally->dropped += meta.value("dropped", 0);
}

// The card (the source's, with what this run made), and the folder swapped in.
AugmentReport FinishOutput(dataset::SplitAssembler& assembler, const json& run, const Tally& t,
                           const fs::path& out) {
  const fs::path dir = run["source_dir"].get<std::string>();
  json sources = json::array(), per_split = json::object(), hist = json::object();
  for (const json& f : run["source_files"]) {
    sources.push_back(
        {{"path", (dir / f["name"].get<std::string>()).lexically_relative(out).string()},
         {"sha256", f["sha256"]},
         {"bytes", f["bytes"]}});
  }
  for (const char* name : {"train", "val", "test"})
    per_split[name] = t.sequences.count(name) ? t.sequences.at(name) : 0;
  for (const auto& [k, n] : t.histogram) hist[std::to_string(k)] = n;
  json card = run["source_card"];
  card["tool"] = {{"name", "avd-augment"}, {"version", VersionString()}};
  card["config"] = run["config"];
  card["sources"] = sources;
  card["rejected"] = json::array();
  card["augment"] = {{"source_dataset", dir.lexically_relative(out).string()},
                     {"source_dataset_sha256", run["source_card_sha256"]},
                     {"store", run["store"]},
                     {"seed", run["seed"]},
                     {"count", run["count"]},
                     {"config", run["config"]},
                     {"sequences", per_split},
                     {"events_histogram", hist},
                     {"dropped_occluded", t.dropped},
                     {"source_without_masks", run["source_without_masks"]}};
  const dataset::SplitAssembler::Result res = assembler.Finish(card);
  AugmentReport rep;
  rep.out = res.out;
  rep.sequences = t.sequences;
  rep.events = t.events;
  rep.dropped_occluded = t.dropped;
  rep.events_histogram = t.histogram;
  for (const char* f : {"train.h5", "val.h5", "test.h5"}) {
    std::error_code ec;
    rep.bytes += fs::file_size(res.out / f, ec);
  }
  return rep;
}
}  // namespace

const OutputKind& AugmentOutputKind() {
  static const OutputKind k{"avd-augment", "dataset", "dataset.json", "avd-dataset", "/tool/name"};
  return k;
}

const OutputKind& AugmentShardOutputKind() {
  static const OutputKind k{"avd-augment", "shard", "shard.json", "avd-augment-shard", ""};
  return k;
}

json AugmentReport::ToJson() const {
  json hist = json::object();
  for (const auto& [k, n] : events_histogram) hist[std::to_string(k)] = n;
  return {{"out", out.string()},      {"sequences", sequences},
          {"events", events},         {"dropped_occluded", dropped_occluded},
          {"events_histogram", hist}, {"seconds", seconds},
          {"bytes", bytes},           {"shard", shard}};
}

namespace {
Made MakeOne(const SourceSplit& sp, const SequencePlan& plan, const AugmentOptions& o) {
  Made m;
  const SourceSeq& b = sp.seqs[plan.base];
  for (EventRecord e : b.events) {
    e.mask_label = 1;
    m.events.push_back(e);
  }
  for (size_t k = 0; k < plan.pastes.size(); ++k)
    PasteOne(sp, plan, plan.pastes[k], static_cast<int>(k) + 2, o, &m);
  Occlude(*sp.reader, b.id, o, &m);
  KeepUnderFullScale(sp.reader->Read(b.id, false, false).audio, &m.delta);
  int index = 0;
  std::sort(m.events.begin(), m.events.end(),
            [](const auto& x, const auto& y) { return x.t_audio_s < y.t_audio_s; });
  for (EventRecord& e : m.events) {
    e.sequence = plan.id;
    e.event = index++;
  }
  return m;
}

struct Job {
  const SourceSplit* split;
  SequencePlan plan;
};

struct Done {
  json meta;  // split, attrs, events, dropped, order
  fs::path entry;
};

// Every augmented sequence of the run, planned (cheap: no pixel is read), in the output order.
std::vector<Job> PlanAll(const Source& src, const AugmentOptions& o, int* without_masks) {
  std::vector<const SourceSplit*> usable;
  *without_masks = 0;
  int without_events = 0;
  for (const auto& sp : src.splits) {
    *without_masks += sp->without_masks;
    without_events += sp->without_events;
    if (sp->seqs.size() >= 2) usable.push_back(sp.get());
  }
  if (usable.empty()) {
    throw Error(
        kComponent,
        StrCat(src.dir.string(), ": no split has two sequences with masks and truth events (",
               *without_masks, " sequence(s) without masks, ", without_events,
               " with masks but no impact of known time): cut-and-paste needs the "
               "objects' masks and their impacts' times (synthetic sessions have both)"));
  }
  const std::vector<int> counts = SplitCounts(usable, o.count);
  std::vector<Job> jobs;
  for (size_t i = 0; i < usable.size(); ++i) {
    for (int j = 0; j < counts[i]; ++j) {
      Job job{usable[i], PlanSequence(*usable[i], j, o)};
      job.plan.order = jobs.size();
      jobs.push_back(std::move(job));
    }
  }
  return jobs;
}

// Makes the sequences of `todo` on the pool; `take` gets each in order.
void MakeAll(Source& src, const std::vector<const Job*>& todo, const AugmentOptions& o,
             const fs::path& entries, const std::function<void(Done&)>& take) {
  Progress progress(o.shard_count > 0 ? "avd-augment: shard sequences" : "avd-augment: sequences",
                    static_cast<int64_t>(todo.size()), o.progress && StderrIsTerminal());
  ParallelOrdered<Done>(
      todo.size(), ParallelOptions{.jobs = o.jobs},
      [&](size_t i) {
        const Job& job = *todo[i];
        const SourceSplit& sp = *job.split;
        const Made m = MakeOne(sp, job.plan, o);
        Done d;
        d.entry = entries / (job.plan.id + ".h5");
        const fs::path tmp = entries / (job.plan.id + ".h5.partial");
        WriteEntry(sp, job.plan, m, o, tmp);
        fs::rename(tmp, d.entry);
        json events = json::array();
        for (const EventRecord& e : m.events) events.push_back(ToJson(e));
        d.meta = {{"split", sp.name},
                  {"attrs",
                   SequenceAttrs(sp, job.plan, m, o, src.BaseSha(sp, sp.seqs[job.plan.base].id))},
                  {"events", events},
                  {"dropped", m.dropped},
                  {"order", job.plan.order}};
        return d;
      },
      [&](size_t, Outcome<Done>& r) {
        take(r.value());  // any failure stops the run: a partial dataset is no result
        progress.Advance();
        return true;
      });
  progress.Finish();
}
}  // namespace

AugmentReport Augment(const AugmentOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.Check();
  const bool sharded = o.shard_count > 0;
  std::vector<fs::path> inputs = {o.dataset};
  inputs.insert(inputs.end(), o.also_read.begin(), o.also_read.end());
  const OutputTarget target(o.out, sharded ? AugmentShardOutputKind() : AugmentOutputKind(),
                            inputs);
  const fs::path& out = target.path();
  Source src;
  LoadSource(o.dataset, &src);
  int without_masks = 0;
  const std::vector<Job> jobs = PlanAll(src, o, &without_masks);
  const json run = RunInfo(src, o, without_masks);
  std::vector<const Job*> todo;
  for (const Job& j : jobs) {
    if (!sharded ||
        static_cast<int>(j.plan.order % static_cast<size_t>(o.shard_count)) == o.shard_index - 1)
      todo.push_back(&j);
  }
  AugmentReport rep;
  if (sharded) {
    // A shard folder: its entries and shard.json, joined by MergeAugmentShards.
    std::error_code ec;
    fs::remove_all(out / "entries", ec);
    fs::create_directories(out / "entries");
    json metas = json::array();
    MakeAll(src, todo, o, out / "entries", [&](Done& d) {
      d.meta["entry"] = d.entry.filename().string();
      d.meta["entry_sha256"] = Sha256File(d.entry);
      metas.push_back(std::move(d.meta));
    });
    const json shard = {
        {"format", "avd-augment-shard"},           {"version", 1}, {"key", Sha256Hex(run.dump())},
        {"shard", {o.shard_index, o.shard_count}}, {"run", run},   {"sequences", metas}};
    WriteFileAtomic(out / "shard.json", shard.dump(2) + "\n");
    rep.out = out;
    rep.shard = true;
    for (const json& m : metas) rep.sequences[m["split"].get<std::string>()] += 1;
  } else {
    // Entries are staged beside the output and joined in order.
    const fs::path entries_base = fs::path(out.string() + ".entries");
    RemoveStaleStages(entries_base);
    const fs::path entries = StagingPath(entries_base);
    fs::create_directories(entries);
    struct Cleanup {
      fs::path p;
      ~Cleanup() {
        std::error_code ec;
        fs::remove_all(p, ec);
      }
    } cleanup{entries};
    dataset::SplitAssembler assembler(out, StrCat("avd-augment ", VersionString()),
                                      static_cast<int64_t>(todo.size()), false);
    Tally tally;
    MakeAll(src, todo, o, entries, [&](Done& d) {
      AddSequence(assembler, d.meta, d.entry, run, out, &tally);
      std::error_code ec;
      fs::remove(d.entry, ec);
    });
    rep = FinishOutput(assembler, run, tally, out);
  }
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

AugmentReport MergeAugmentShards(const std::vector<fs::path>& shards, const fs::path& out_in,
                                 bool progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (shards.empty()) throw Error(kComponent, "merge: no shard folders given", ErrorKind::kUsage);
  const std::vector<json> docs = ReadShardSet(
      shards,
      {"avd-augment", "avd-augment-shard", 1, "key", "other source, config, seed, count", ""},
      kComponent);
  const json& run = docs.front()["run"];
  std::vector<fs::path> inputs = shards;
  inputs.emplace_back(run["source_dir"].get<std::string>());
  const OutputTarget target(out_in, AugmentOutputKind(), inputs);
  std::vector<std::pair<const json*, fs::path>> seqs;
  for (const json& s : docs) {
    for (const json& m : s["sequences"])
      seqs.emplace_back(
          &m, fs::path(s["dir"].get<std::string>()) / "entries" / m["entry"].get<std::string>());
  }
  using Seq = std::pair<const json*, fs::path>;
  std::sort(seqs.begin(), seqs.end(), [](const Seq& x, const Seq& y) {
    return (*x.first)["order"].get<size_t>() < (*y.first)["order"].get<size_t>();
  });
  dataset::SplitAssembler assembler(target.path(), StrCat("avd-augment ", VersionString()),
                                    static_cast<int64_t>(seqs.size()), progress);
  Tally tally;
  for (const auto& [m, entry] : seqs) {
    if (Sha256File(entry) != (*m)["entry_sha256"].get<std::string>()) {
      throw Error(kComponent, StrCat(entry.string(),
                                     ": damaged shard entry (its SHA-256 differs "
                                     "from shard.json's); run that shard again"));
    }
    json meta = *m;
    meta.erase("entry");
    meta.erase("entry_sha256");
    AddSequence(assembler, meta, entry, run, target.path(), &tally);
  }
  AugmentReport rep = FinishOutput(assembler, run, tally, target.path());
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace avd::augment
