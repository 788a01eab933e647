#include "libavd/core/shards.h"

#include <set>

#include "libavd/core/error.h"
#include "libavd/core/json.h"

namespace avd {

std::vector<nlohmann::json> ReadShardSet(const std::vector<std::filesystem::path>& shards,
                                         const ShardSetFormat& f, const std::string& component) {
  if (shards.empty()) throw Error(component, "merge: no shard folders given", ErrorKind::kUsage);
  std::vector<nlohmann::json> docs;
  std::set<int> seen;
  int count = 0;
  nlohmann::json key;
  for (const std::filesystem::path& dir : shards) {
    const std::filesystem::path sj = dir / "shard.json";
    std::error_code ec;
    if (!std::filesystem::exists(sj, ec))
      throw Error(component, StrCat(dir.string(), ": not a shard folder (no shard.json)"));
    nlohmann::json s = avd::json::ParseFile(sj);
    if (s.value("format", "") != f.format || s.value("version", 0) != f.version) {
      throw Error(component, StrCat(sj.string(), ": not a shard of this ", f.tool, " (format ",
                                    f.format, " version ", f.version, ")", f.stale_advice));
    }
    const int k = s["shard"][0], n = s["shard"][1];
    if (docs.empty()) {
      key = s[f.key];
      count = n;
    } else if (s[f.key] != key || n != count) {
      throw Error(component, StrCat(sj.string(), ": belongs to another run (", f.other_run,
                                    " or shard count)"));
    }
    if (!seen.insert(k).second)
      throw Error(component, StrCat(sj.string(), ": shard ", k, "/", n, " is given twice"));
    s["dir"] = dir.string();
    docs.push_back(std::move(s));
  }
  std::string missing;
  for (int k = 1; k <= count; ++k) {
    if (!seen.count(k)) missing += StrCat(missing.empty() ? "" : ", ", k, "/", count);
  }
  if (!missing.empty()) throw Error(component, StrCat("merge: missing shard(s) ", missing));
  return docs;
}

}  // namespace avd
