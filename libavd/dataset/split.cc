#include "libavd/dataset/split.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

#include "libavd/core/error.h"
#include "libavd/core/splitmix.h"

namespace avd::dataset {
namespace {
constexpr const char* kComponent = "dataset.split";

// SplitMix64: the shuffles depend on the seed only, never on the platform's std::shuffle.
uint64_t Mix(uint64_t x) { return SplitMix64Of(x); }
uint64_t HashString(const std::string& s, uint64_t seed) {
  uint64_t h = Mix(seed);
  for (unsigned char c : s) h = Mix(h ^ c);
  return h;
}
}  // namespace

const char* SplitName(Split s) {
  switch (s) {
    case Split::kTrain:
      return "train";
    case Split::kVal:
      return "val";
    case Split::kTest:
      return "test";
  }
  return "?";
}

SplitBy ParseSplitBy(const std::string& s) {
  if (s == "sequence") return SplitBy::kSequence;
  if (s == "object") return SplitBy::kObject;
  if (s == "session") return SplitBy::kSession;
  throw Error(kComponent, StrCat("split-by '", s, "' is not one of sequence, object, session"),
              ErrorKind::kUsage);
}

const char* SplitByName(SplitBy b) {
  switch (b) {
    case SplitBy::kSequence:
      return "sequence";
    case SplitBy::kObject:
      return "object";
    case SplitBy::kSession:
      return "session";
  }
  return "?";
}

void SplitOptions::Check() const {
  CheckOption(train >= 0 && val >= 0 && test >= 0 && train + val + test > 0, kComponent,
              "split ratios must be >= 0 and not all 0");
}

std::vector<Split> AssignSplits(const std::vector<SplitUnit>& units, const SplitOptions& o) {
  o.Check();
  // Groups: each sequence alone, or all sequences of one object / session together.
  std::map<std::string, std::vector<size_t>> groups;
  for (size_t i = 0; i < units.size(); ++i) {
    const std::string key =
        o.by == SplitBy::kSequence ? "seq:" + units[i].id : "grp:" + units[i].group;
    groups[key].push_back(i);
  }
  // A group's stratum: the most common among its members (ties: the smallest name).
  struct G {
    std::string key, stratum;
    uint64_t order;
    size_t size;
  };
  std::map<std::string, std::vector<G>> strata;
  for (const auto& [key, members] : groups) {
    std::map<std::string, int> votes;
    for (size_t i : members) ++votes[units[i].stratum];
    std::string stratum = votes.begin()->first;
    int best = 0;
    for (const auto& [name, n] : votes) {
      if (n > best) {
        best = n;
        stratum = name;
      }
    }
    strata[stratum].push_back({key, stratum, HashString(key, o.seed), members.size()});
  }
  // Strata in a shuffled order, members shuffled within: one long list of groups.
  std::vector<std::pair<uint64_t, std::string>> strata_order;
  strata_order.reserve(strata.size());
  for (const auto& [name, unused] : strata)
    strata_order.emplace_back(HashString("stratum:" + name, o.seed), name);
  std::sort(strata_order.begin(), strata_order.end());
  std::vector<const G*> list;
  for (const auto& [h, name] : strata_order) {
    auto& gs = strata[name];
    std::sort(gs.begin(), gs.end(), [](const G& a, const G& b) { return a.order < b.order; });
    for (const G& g : gs) list.push_back(&g);
  }
  // Interleave: each next group goes to the split furthest below its share so far (counting
  // sequences), which spreads every stratum and meets the global ratios.
  const double total_ratio = o.train + o.val + o.test;
  const double share[3] = {o.train / total_ratio, o.val / total_ratio, o.test / total_ratio};
  double assigned[3] = {0, 0, 0};
  double seen = 0;
  std::map<std::string, Split> split_of;
  for (const G* g : list) {
    seen += static_cast<double>(g->size);
    int pick = 0;
    double best_deficit = -1e300;
    for (int s = 0; s < 3; ++s) {
      if (share[s] <= 0) continue;
      const double deficit = share[s] * seen - assigned[s];
      if (deficit > best_deficit + 1e-12) {
        best_deficit = deficit;
        pick = s;
      }
    }
    assigned[pick] += static_cast<double>(g->size);
    split_of[g->key] = static_cast<Split>(pick);
  }
  std::vector<Split> out(units.size(), Split::kTrain);
  for (const auto& [key, members] : groups) {
    for (size_t i : members) out[i] = split_of[key];
  }
  return out;
}

}  // namespace avd::dataset
