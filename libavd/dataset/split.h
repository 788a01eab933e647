// Leakage-free splits (paper §V: 80/10/10 on raw sequences, before any augmentation):
// deterministic from a seed, assigned per raw sequence (or per object or session group),
// stratified by material and distance bin.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace avd::dataset {

enum class SplitBy { kSequence, kObject, kSession };
enum class Split { kTrain = 0, kVal = 1, kTest = 2 };
const char* SplitName(Split s);
SplitBy ParseSplitBy(const std::string& s);  // "sequence", "object", "session"
const char* SplitByName(SplitBy b);

struct SplitOptions {
  double train = 0.8, val = 0.1, test = 0.1;
  uint64_t seed = 0;
  SplitBy by = SplitBy::kSequence;
  void Check() const;
};

struct SplitUnit {
  std::string id;       // sequence id
  std::string group;    // object or session name under kObject / kSession
  std::string stratum;  // "wood/far"
};

// One split per unit (in the units' order). Global counts follow the ratios by largest
// remainder; within the order of shuffled strata, splits are interleaved so every stratum is
// spread over the splits in proportion. Units sharing a group always share a split.
std::vector<Split> AssignSplits(const std::vector<SplitUnit>& units, const SplitOptions& options);

}  // namespace avd::dataset
