// The shard.json files of a merge (avd-build, avd-augment, avd-eval: `--shard K/N` then `merge`),
// checked to be one whole run before anything is joined: each folder a shard of this tool's format
// and version, all with one run key and shard count, each K once, none missing (named).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace avd {

struct ShardSetFormat {
  std::string tool;          // "avd-augment", named in messages
  std::string format;        // shard.json's "format" ("avd-augment-shard")
  int version = 1;           // ... and "version"
  std::string key = "key";   // the field two shards of one run share
  std::string other_run;     // what differs in another run ("other source, config, ...")
  std::string stale_advice;  // after "not a shard of this <tool>": what to do ("" or "; ...")
};

// The parsed shard.json of each folder, in the order given, each with "dir" added. Errors
// (avd::Error under `component`, exit 1) name the file: no shard.json, another format or version,
// another run, a shard given twice; "merge: missing shard(s) 2/4, 3/4" for an incomplete set.
std::vector<nlohmann::json> ReadShardSet(const std::vector<std::filesystem::path>& shards,
                                         const ShardSetFormat& format,
                                         const std::string& component);

}  // namespace avd
