#include "libavd/dataset/build.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/parallel.h"
#include "libavd/core/paths.h"
#include "libavd/core/progress.h"
#include "libavd/core/rle.h"
#include "libavd/core/shards.h"
#include "libavd/core/stats.h"
#include "libavd/core/version.h"
#include "libavd/dataset/assembler.h"
#include "libavd/dataset/build_internal.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"
#include "libavd/dataset/manifest.h"
#include "libavd/lidar/cloud.h"
#include "libavd/media/audio_reader.h"
#include "libavd/media/video_reader.h"
#include "libavd/stereo/depth_map.h"

namespace fs = std::filesystem;

namespace avd::dataset {
using build_detail::kComponent;
using build_detail::MakePlan;
using build_detail::Plan;
using build_detail::ProcessClip;
using build_detail::Seq;
using nlohmann::json;
namespace {

// ----------------------------------------------------------------------------------------
// Assembly: the same code joins an unsharded build and merged shards, so both give the same
// bytes.

struct Assembly {
  json config;
  json sessions = json::array();
  json seqs =
      json::array();  // metas in global order, each {"attrs", "events", "entry", "split", "order"}
  json rejected = json::array();
  std::string plan_key;
};

// The build's card around what the assembler counts (dataset.json, docs/dataset.md).
json BuildCard(const json& config, const json& sessions, const json& sources,
               const json& rejected) {
  return {{"format", "avd-dataset"},
          {"version", 1},
          {"tool", {{"name", "avd-build"}, {"version", VersionString()}}},
          {"config", config},
          {"bins_m", config["bins_m"]},
          {"bin_names", RangeBins(config["bins_m"].get<std::vector<double>>()).names()},
          {"sessions", sessions},
          {"sources", sources},
          {"rejected", rejected}};
}

BuildReport ReportOf(const SplitAssembler::Result& r, const json& rejected) {
  BuildReport rep;
  rep.out = r.out;
  rep.sequences = r.sequences;
  rep.train = r.train;
  rep.val = r.val;
  rep.test = r.test;
  rep.events = r.events;
  rep.estimated_events = r.estimated_events;
  for (const json& x : rejected)
    rep.rejected.push_back({x["session"], x["clip"], x["path"], x["reason"]});
  for (const json& z : r.zed_missing)
    rep.zed_missing.push_back({z["sequence"], z["path"], z["reason"]});
  return rep;
}

}  // namespace

namespace {

// The files every session contributes (manifest, truth, lidar scans), keyed by their dataset path.
void SessionSources(const Plan& plan, std::map<std::string, json>* sources) {
  std::error_code ec;
  for (const Session& s : plan.sessions) {
    // The manifest and the truth were hashed as they were read (LoadSession): not read again.
    auto add = [&](const fs::path& p, const std::string& known_sha256) {
      const std::string rel = s.name + "/" + p.lexically_relative(s.dir).string();
      if (!sources->count(rel)) {
        (*sources)[rel] = {{"path", rel},
                           {"sha256", known_sha256.empty() ? Sha256File(p) : known_sha256},
                           {"bytes", fs::file_size(p)}};
      }
    };
    add(s.dir / "session.json", s.manifest_sha256);
    if (s.truth_path) add(*s.truth_path, s.truth_sha256);
    for (const AnchorSpec& an : s.anchors) {
      if (an.lidar && fs::is_regular_file(*an.lidar, ec)) add(*an.lidar, "");
    }
  }
}

json SourceList(const std::map<std::string, json>& sources) {
  json out = json::array();
  for (const auto& [path, src] : sources) out.push_back(src);
  return out;
}

json RejectedRow(const json& attrs, size_t order, const std::string& reason) {
  return {{"session", attrs["session"]},
          {"clip", attrs["clip"]},
          {"path", attrs["source"]},
          {"reason", reason},
          {"order", order}};
}

// The same recording must not be used twice (a --session given twice under two names, or two
// sessions sharing a clip): it could land in train and in test. The first in the global order is
// kept and later copies are rejected, by the unsharded build and by the merge alike.
class DuplicateFilter {
 public:
  // Empty when `meta`'s clip is new, else why it is rejected.
  std::string Check(const json& meta) {
    const std::string sha = meta["attrs"]["source_sha256"];
    // A long recording's takes share its file; each is a sequence once.
    const std::string take = meta["attrs"].value("take", "");
    const auto [it, fresh] = first_.emplace(take.empty() ? sha : sha + "#" + take,
                                            meta["attrs"]["id"].get<std::string>());
    if (fresh) return "";
    return StrCat("the same recording as ", it->second, " (SHA-256 ", sha.substr(0, 16),
                  "...): a clip is used once, or it could be in two splits");
  }

 private:
  std::map<std::string, std::string> first_;
};

// A dataset with no sequence is no result: it must not replace a previous one.
void CheckSomeAccepted(size_t accepted, const json& rejected) {
  if (accepted > 0) return;
  std::string first = rejected.empty() ? std::string("there were no clips")
                                       : rejected[0]["reason"].get<std::string>();
  throw Error(kComponent,
              StrCat("no sequence was accepted (", rejected.size(),
                     " clip(s) rejected; first: ", first, "): nothing was written or replaced"));
}
}  // namespace

const OutputKind& DatasetOutputKind() {
  static const OutputKind k{"avd-build", "dataset", "dataset.json", "avd-dataset", "/tool/name"};
  return k;
}

const OutputKind& ShardOutputKind() {
  static const OutputKind k{"avd-build", "shard", "shard.json", "avd-build-shard", ""};
  return k;
}

namespace {
// This run's sequences: all, or every N-th of a shard.
std::vector<Seq*> ShardSeqs(Plan& plan, const BuildOptions& o) {
  std::vector<Seq*> todo;
  for (Seq& q : plan.seqs) {
    if (o.shard_count == 0 ||
        static_cast<int>(q.order % static_cast<size_t>(o.shard_count)) == o.shard_index - 1)
      todo.push_back(&q);
  }
  return todo;
}

// Where entries are cached: a shard's own entries/ folder, --cache, or <out>.cache; never over an
// input or the output (checked before any work; the folder is made once the plan holds).
fs::path CacheFolder(const BuildOptions& o, const fs::path& out, std::vector<fs::path> inputs) {
  if (o.shard_count > 0) return out / "entries";
  if (o.cache_dir.empty()) return fs::path(out.string() + ".cache");
  fs::path cache = NormalizeOutputPath(o.cache_dir, "--cache");
  inputs.push_back(out);
  CheckNoOverlap(cache, inputs, "--cache");
  return cache;
}

// What a build knows before any clip is decoded, and what its clips add.
struct BuildRun {
  const BuildOptions& o;
  fs::path out, cache;
  Assembly a;
  std::map<std::string, json> sources;
  std::unique_ptr<SplitAssembler> assembler;  // unsharded: the split files, filled in order
  int reused = 0;
};

// Decodes the clips on the pool; this thread takes each result in the global order (so the
// bytes do not depend on timing): a rejection is recorded (or, with --strict, stops the build),
// an accepted sequence goes into the split files.
void RunClips(BuildRun& run, const std::vector<Seq*>& todo) {
  const BuildOptions& o = run.o;
  const bool sharded = o.shard_count > 0;
  const ParallelOptions pool{.jobs = o.jobs};
  const int decoder_threads =
      std::max(1, static_cast<int>(std::max(1u, std::thread::hardware_concurrency())) /
                      pool.Workers(todo.size()));
  struct ClipDone {
    json meta;
    fs::path entry;
    bool reused = false;
  };
  Progress progress(sharded ? "avd-build: shard clips" : "avd-build: clips",
                    static_cast<int64_t>(todo.size()), o.progress && StderrIsTerminal());
  DuplicateFilter duplicates;
  std::exception_ptr strict_failure;
  ParallelOrdered<ClipDone>(
      todo.size(), pool,
      [&](size_t i) {
        Seq& q = *todo[i];
        ClipDone d;
        try {
          d.meta = ProcessClip(q, run.cache, o, decoder_threads, &d.entry, &d.reused);
        } catch (const Error&) {
          throw;
        } catch (const std::exception& e) {
          // Not only our own errors: whatever one clip does (a filesystem error, no memory for
          // its frames) rejects that clip, not the batch.
          throw Error(kComponent, StrCat(q.clip->path.string(), ": ", e.what()));
        }
        return d;
      },
      [&](size_t i, Outcome<ClipDone>& r) {
        progress.Advance();
        const Seq& q = *todo[i];
        std::string reason = r.message();
        if (!reason.empty() && o.strict) {
          strict_failure = std::make_exception_ptr(
              Error(kComponent, StrCat("--strict: ", q.id, " rejected: ", reason)));
          return false;
        }
        // Duplicates are found by the merge of shards, over all of them.
        if (reason.empty() && !sharded) reason = duplicates.Check(r.value().meta);
        if (!reason.empty()) {
          run.a.rejected.push_back(RejectedRow(q.attrs, q.order, reason));
          LogWarning("avd-build", StrCat("rejected ", q.id, ": ", reason));
          return true;
        }
        ClipDone& d = r.value();
        run.reused += d.reused ? 1 : 0;
        if (run.assembler) {
          for (const json& src : d.meta["sources"])
            run.sources[src["path"].get<std::string>()] = src;
          run.assembler->Add(d.meta, d.entry);
        }
        run.a.seqs.push_back(std::move(d.meta));
        return true;
      });
  progress.Finish();
  if (strict_failure) std::rethrow_exception(strict_failure);
}

// A shard's result: shard.json, from which the merge reads each sequence's own sources, entry
// hash and ZED notes.
BuildReport WriteShard(const BuildRun& run) {
  const BuildOptions& o = run.o;
  const json shard = {{"format", "avd-build-shard"},
                      {"version", 2},
                      {"plan_key", run.a.plan_key},
                      {"shard", {o.shard_index, o.shard_count}},
                      {"config", run.a.config},
                      {"sessions", run.a.sessions},
                      {"sources", SourceList(run.sources)},
                      {"sequences", run.a.seqs},
                      {"rejected", run.a.rejected}};
  WriteFileAtomic(run.out / "shard.json", shard.dump(2) + "\n");
  BuildReport rep;
  rep.out = run.out;
  rep.shard = true;
  rep.sequences = static_cast<int>(run.a.seqs.size());
  for (const json& r : run.a.rejected)
    rep.rejected.push_back({r["session"], r["clip"], r["path"], r["reason"]});
  return rep;
}
}  // namespace

BuildReport Build(const BuildOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  o.Check();
  const bool sharded = o.shard_count > 0;
  std::vector<fs::path> inputs = o.sessions;
  inputs.insert(inputs.end(), o.also_read.begin(), o.also_read.end());
  // Before any work: the output is normalised, never over an input, locked, and only ever a
  // previous output of this tool.
  const OutputTarget target(o.out, sharded ? ShardOutputKind() : DatasetOutputKind(), inputs);
  BuildRun run{o, target.path(), CacheFolder(o, target.path(), inputs), {}, {}, nullptr, 0};
  Plan plan = MakePlan(o);
  fs::create_directories(run.cache);
  RemoveStaleTemps(run.cache);  // entries half-written by killed runs
  const std::vector<Seq*> todo = ShardSeqs(plan, o);
  run.a.config = BuildConfigJson(o);
  run.a.plan_key = plan.key;
  for (const Session& s : plan.sessions) {
    run.a.sessions.push_back(
        {{"name", s.name}, {"manifest_sha256", s.manifest_sha256}, {"clips", s.clips.size()}});
  }
  SessionSources(plan, &run.sources);
  if (!sharded) {
    run.assembler = std::make_unique<SplitAssembler>(run.out, StrCat("avd-build ", VersionString()),
                                                     static_cast<int64_t>(todo.size()), false);
  }
  RunClips(run, todo);
  BuildReport rep;
  if (sharded) {
    rep = WriteShard(run);
  } else {
    CheckSomeAccepted(run.a.seqs.size(), run.a.rejected);
    for (json& r : run.a.rejected) r.erase("order");
    rep = ReportOf(run.assembler->Finish(BuildCard(run.a.config, run.a.sessions,
                                                   SourceList(run.sources), run.a.rejected)),
                   run.a.rejected);
  }
  rep.reused = run.reused;
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

namespace {
// An entry of a shard whose bytes no longer hash to what its shard.json recorded: the merge
// stops (nothing is replaced) and says which shard to run again; that run decodes it anew.
void CheckShardEntry(const fs::path& entry, const json& meta, const json& shard) {
  const std::string want = meta.value("entry_sha256", std::string());
  if (!want.empty() && Sha256File(entry) == want) return;
  throw Error(
      kComponent,
      StrCat(
          entry.string(), ": damaged shard entry (",
          want.empty() ? "no recorded hash" : "its SHA-256 differs from shard.json's",
          "); run shard ", shard["shard"][0].get<int>(), "/", shard["shard"][1].get<int>(),
          " again (avd-build ... --shard K/N --out the same folder): it decodes that clip anew"));
}
}  // namespace

BuildReport MergeShards(const std::vector<fs::path>& shards, const fs::path& out_in,
                        bool progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (shards.empty()) throw Error(kComponent, "merge: no shard folders given", ErrorKind::kUsage);
  const OutputTarget target(out_in, DatasetOutputKind(), shards);
  Assembly a;
  std::vector<std::pair<json, const json*>> seqs;  // meta, its shard.json
  const std::vector<json> docs = ReadShardSet(
      shards,
      {"avd-build", "avd-build-shard", 2, "plan_key", "other sessions, config", "; build it again"},
      kComponent);
  a.plan_key = docs.front()["plan_key"];
  a.config = docs.front()["config"];
  a.sessions = docs.front()["sessions"];
  json rejected = json::array();
  std::map<std::string, json> sources;
  for (const json& s : docs) {
    for (const json& r : s["rejected"]) rejected.push_back(r);
    for (const json& src : s["sources"]) sources[src["path"].get<std::string>()] = src;
  }
  for (const json& s : docs) {
    for (const json& m : s["sequences"]) seqs.emplace_back(m, &s);
  }
  auto by_order = [](const json& x, const json& y) {
    return x["order"].get<size_t>() < y["order"].get<size_t>();
  };
  std::sort(seqs.begin(), seqs.end(),
            [&](const auto& x, const auto& y) { return by_order(x.first, y.first); });
  // The same rule as the unsharded build, over every shard: later copies of a recording go.
  DuplicateFilter duplicates;
  std::vector<std::pair<json, const json*>> kept;
  for (auto& [m, shard] : seqs) {
    const std::string why = duplicates.Check(m);
    if (why.empty()) {
      kept.emplace_back(std::move(m), shard);
    } else {
      rejected.push_back(RejectedRow(m["attrs"], m["order"].get<size_t>(), why));
    }
  }
  std::sort(rejected.begin(), rejected.end(), by_order);
  CheckSomeAccepted(kept.size(), rejected);
  for (json& r : rejected) r.erase("order");
  for (const auto& [m, shard] : kept) {
    for (const json& src : m["sources"]) sources[src["path"].get<std::string>()] = src;
  }
  SplitAssembler assembler(target.path(), StrCat("avd-build ", VersionString()),
                           static_cast<int64_t>(kept.size()), progress);
  for (const auto& [m, shard] : kept) {
    const fs::path entry =
        fs::path((*shard)["dir"].get<std::string>()) / "entries" / m["entry"].get<std::string>();
    CheckShardEntry(entry, m, *shard);
    assembler.Add(m, entry);
  }
  BuildReport rep = ReportOf(
      assembler.Finish(BuildCard(a.config, a.sessions, SourceList(sources), rejected)), rejected);
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace avd::dataset
