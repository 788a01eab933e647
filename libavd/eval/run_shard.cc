#include "libavd/eval/run_shard.h"

#include <algorithm>
#include <map>
#include <sstream>
#include <string>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/core/shards.h"

namespace avd::eval {
namespace {
constexpr const char* kComponent = "eval.shard";
namespace fs = std::filesystem;
using nlohmann::json;
}  // namespace

const OutputKind& RunShardOutputKind() {
  static const OutputKind k{"avd-eval", "shard", "shard.json", "avd-eval-shard", ""};
  return k;
}

const OutputKind& CalibrateShardOutputKind() {
  static const OutputKind k{"avd-eval", "calibration shard", "shard.json",
                            "avd-eval-calibrate-shard", ""};
  return k;
}

void WriteRunShard(const fs::path& dir_in, const json& run, int k, int n,
                   const std::vector<Prediction>& predictions, const RunTiming& timing,
                   const OutputKind& kind) {
  const char* flag = &kind == &RunShardOutputKind() ? "--report" : "--out";
  const fs::path dir = NormalizeOutputPath(dir_in, flag);
  CheckReplaceable(dir, kind, flag);
  json sequences = json::array();
  for (size_t i = 0; i < timing.sequence_ids.size(); ++i)
    sequences.push_back({{"id", timing.sequence_ids[i]}, {"place", timing.sequence_places[i]}});
  const json shard = {
      {"format", kind.format},
      {"version", 1},
      {"key", Sha256Hex(run.dump())},
      {"shard", {k, n}},
      {"run", run},
      {"sequences", sequences},
      {"timing",
       {{"seconds", timing.seconds}, {"sequences", timing.sequences}, {"frames", timing.frames}}}};
  RemoveStaleStages(dir);
  const fs::path stage = StagingPath(dir);
  std::error_code ec;
  fs::remove_all(stage, ec);
  fs::create_directories(stage);
  try {
    WritePredictions(stage / "predictions.jsonl", predictions);
    std::string lines;
    for (const json& j : timing.notes) lines += j.dump() + "\n";
    WriteFileAtomic(stage / "notes.jsonl", lines);
    WriteFileAtomic(stage / "shard.json", shard.dump(2) + "\n");  // the marker, last
    SwapDirectoryInto(stage, dir);
  } catch (...) {
    fs::remove_all(stage, ec);
    throw;
  }
}

MergedRun MergeRunShards(const std::vector<fs::path>& shards, const OutputKind& kind) {
  const std::vector<json> docs =
      ReadShardSet(shards,
                   {StrCat("avd-eval ", &kind == &RunShardOutputKind() ? "run" : "calibrate"),
                    kind.format, 1, "key", "other dataset, split, calibration, rates, options", ""},
                   kComponent);
  MergedRun m;
  m.run = docs.front()["run"];
  // Each sequence's predictions and notes, by its place in the whole run.
  std::map<int, std::pair<std::vector<Prediction>, std::vector<json>>> by_place;
  for (const json& d : docs) {
    const fs::path dir = d["dir"].get<std::string>();
    std::map<std::string, int> place;
    for (const json& s : d["sequences"]) {
      place[s["id"].get<std::string>()] = s["place"].get<int>();
      by_place[s["place"].get<int>()];  // a sequence with nothing found is still a place
    }
    auto place_of = [&](const std::string& id, const fs::path& file) {
      const auto it = place.find(id);
      if (it == place.end())
        throw Error(kComponent, StrCat(file.string(), ": sequence ", id,
                                       " is not one of the shard's (shard.json)"));
      return it->second;
    };
    for (Prediction& p : ReadPredictions(dir / "predictions.jsonl")) {
      const int at = place_of(p.sequence, dir / "predictions.jsonl");
      by_place[at].first.push_back(std::move(p));
    }
    std::istringstream notes(ReadFile(dir / "notes.jsonl"));
    for (std::string line; std::getline(notes, line);) {
      if (line.empty()) continue;
      json j = avd::json::Parse(line, (dir / "notes.jsonl").string());
      const int at = place_of(j.value("sequence", ""), dir / "notes.jsonl");
      by_place[at].second.push_back(std::move(j));
    }
    m.timing.seconds += d["timing"]["seconds"].get<double>();
    m.timing.sequences += d["timing"]["sequences"].get<int>();
    m.timing.frames += d["timing"]["frames"].get<int>();
  }
  for (auto& [at, pn] : by_place) {
    for (Prediction& p : pn.first) m.predictions.push_back(std::move(p));
    for (json& j : pn.second) m.timing.notes.push_back(std::move(j));
  }
  return m;
}

}  // namespace avd::eval
