// The draws of avd-augment (docs/augment.md, "Placement"): which base, which sources, where and
// when each is pasted. Every draw of augmented sequence j of a split comes from one SplitMix64
// stream seeded by (seed, split, j), so a sequence is the same whatever the jobs or the shard.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/augment/augment.h"
#include "libavd/augment/paste.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/reader.h"

namespace avd::augment {

// A sequence of the source dataset that can serve as base or source: it has masks and truth.
struct SourceSeq {
  std::string id;
  nlohmann::json attrs;
  std::vector<double> pts_s;
  std::vector<dataset::EventRecord> events;  // truth events, by time
  std::vector<cv::Rect> boxes;               // per frame, the object's mask box (empty: none)
  int width = 0, height = 0, audio_rate = 0;
  int64_t audio_samples = 0;
  double audio_t0_s = 0;
};

struct SourceSplit {
  std::string name;
  std::unique_ptr<dataset::SplitReader> reader;
  std::vector<SourceSeq> seqs;  // the usable ones, in file order
  int without_masks = 0, without_events = 0;
};

// One split of the source dataset, its usable sequences listed.
SourceSplit LoadSourceSplit(const std::filesystem::path& dataset, const std::string& split);

struct PastePlan {
  size_t source = 0;  // index into SourceSplit::seqs
  Placement where;
  std::vector<double> shift_s;  // per source event: the time shift (sequence PTS − source PTS)
  double range_ratio = 1;       // --rerange: new range / source range (1: as recorded)
  std::vector<double> delay_s;  // per source event: the sound's extra delay, (k − 1)·range/v
};

struct SequencePlan {
  std::string split;
  int index = 0;      // within the split
  size_t order = 0;   // over all splits (train, val, test), the output order
  std::string id;     // "aug.<split>.<index>"
  uint64_t seed = 0;  // of its draw stream
  size_t base = 0;
  std::vector<PastePlan> pastes;
  int events = 0;                                     // base and pasted, before any occlusion drop
  nlohmann::json Draws(const SourceSplit& sp) const;  // every draw, for the attributes
};

// Plans augmented sequence `index` of `sp`; throws when no base of the split can take
// events_min events after many tries (sources too long for the bases, too few sequences).
SequencePlan PlanSequence(const SourceSplit& sp, int index, const AugmentOptions& o);

// `count` over the splits in proportion to their usable sequences (largest remainder).
std::vector<int> SplitCounts(const std::vector<const SourceSplit*>& splits, int count);

}  // namespace avd::augment
