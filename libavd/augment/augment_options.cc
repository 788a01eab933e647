// AugmentOptions: its one table of config knobs (augment.json,
// schemas/augment-config.schema.json), and the rules across fields.
#include <cstdint>
#include <limits>

#include "libavd/augment/augment.h"
#include "libavd/core/error.h"

namespace avd::augment {
using nlohmann::json;

namespace {
constexpr const char* kOptions = "augment.options";
using O = AugmentOptions;
using options::Above;
using options::In;

void PlacementKnobs(options::Table<O>& t) {
  const options::Range px = In(-4096, 4096);
  t.Whole(
       "seed", [](O & o) -> auto& { return o.seed; }, In(0, std::numeric_limits<int64_t>::max()),
       "the seed of every draw (bases, sources, placements)")
      .Flag("--seed");
  t.Custom(
      "events", options::ArraySchema(options::NumberSchema(In(1, 64), true), 2, 2),
      [](const json& j, O& o) {
        o.events_min = j.at(0).get<int>();
        o.events_max = j.at(1).get<int>();
      },
      [](const O& o) {
        return json::array({o.events_min, o.events_max});
      },
      "events per augmented sequence, [min, max] (the base's and the pasted objects')");
  t.OneOf(
       "store", [](O & o) -> auto& { return o.store_name; }, {"delta", "full"},
       "delta: patches and sounds over a reference to the base; full: whole frames and audio")
      .Flag("--store");
  t.Pair(
      "placement/dx_px", [](O & o) -> auto& { return o.dx_min_px; },
      [](O & o) -> auto& { return o.dx_max_px; }, px,
      "horizontal shift of a pasted object, drawn in [min, max] pixels");
  t.Pair(
      "placement/dy_px", [](O & o) -> auto& { return o.dy_min_px; },
      [](O & o) -> auto& { return o.dy_max_px; }, px, "vertical shift of a pasted object");
  t.Pair(
      "placement/scale", [](O & o) -> auto& { return o.scale_min; },
      [](O & o) -> auto& { return o.scale_max; }, In(0.25, 4),
      "size jitter of a pasted object ([0.8, 1.25] for the paper's; [1, 1]: none)");
  t.Bool(
       "placement/rerange", [](O & o) -> auto& { return o.rerange; },
       "move each pasted object to a new range: later, fainter sound (1/r) and a smaller image")
      .Flag("--rerange");
  t.Bool(
       "sound/base_air", [](O & o) -> auto& { return o.base_air; },
       "a pasted sound is heard through the base's air (its delay at the base's temperature)")
      .Flag("--base-air");
  t.Pair(
      "placement/rerange_factor", [](O & o) -> auto& { return o.rerange_min; },
      [](O & o) -> auto& { return o.rerange_max; }, In(0.1, 10),
      "with rerange: the new range is k times the old, k log-uniform in [min, max]");
  t.Whole(
      "placement/margin_frames", [](O & o) -> auto& { return o.margin_frames; }, In(0, 10000),
      "a pasted contact stays this many frames inside the sequence");
  t.Number(
      "placement/lead_in_s", [](O & o) -> auto& { return o.lead_in_s; }, In(0, 3600),
      "a pasted contact comes at least this long after the sequence's first frame");
  t.Number(
      "placement/max_pts_jitter_s", [](O & o) -> auto& { return o.max_pts_jitter_s; }, In(0, 1),
      "every frame of a pasted object keeps its source's time to this (the sequence's PTS minus "
      "the source's the same in every frame it is in; 1: any whole-frame shift)");
  t.Number(
      "placement/min_gap_s", [](O & o) -> auto& { return o.min_gap_s; }, In(0, 10),
      "least time between two impacts of a sequence (sound and contact)");
  t.Number(
      "placement/min_gap_px", [](O & o) -> auto& { return o.min_gap_px; }, In(-4096, 4096),
      "least gap between a pasted object's box and every other object's, in every frame "
      "(negative: overlap by that much; -4096: any)");
  t.Bool(
      "placement/keep_order", [](O & o) -> auto& { return o.keep_order; },
      "pasted sounds come in the order of their contacts among the sequence's impacts");
  t.Whole(
       "placement/feather_px", [](O & o) -> auto& { return o.feather_px; }, In(0, 64),
       "0: hard mask; else alpha ramps over this many pixels inside the mask")
      .Flag("--feather-px");
}

void SoundKnobs(options::Table<O>& t) {
  const options::Range s = Above(0, 10);
  t.Number(
      "sound/fade_in_s", [](O & o) -> auto& { return o.fade_in_s; }, s,
      "the cut starts this long before an exact (truth) onset, faded in");
  t.Number(
      "sound/fade_in_estimated_s", [](O & o) -> auto& { return o.fade_in_estimated_s; }, s,
      "... and this long before an estimated one (a real recording's, from the pipeline)");
  t.Number(
      "sound/fade_out_s", [](O & o) -> auto& { return o.fade_out_s; }, s,
      "fade-out at the cut's end");
  t.Number(
      "sound/min_s", [](O & o) -> auto& { return o.min_sound_s; }, s,
      "the cut lasts at least this long after the onset");
  t.Number(
      "sound/max_s", [](O & o) -> auto& { return o.max_sound_s; }, s, "and at most this long");
  t.Number(
      "sound/decay_ratio", [](O & o) -> auto& { return o.decay_ratio; }, Above(0, 1000),
      "the sound has decayed when its 5 ms RMS is under this times the background's");
  t.Whole(
      "occlusion/min_visible_px", [](O & o) -> auto& { return o.min_visible_px; }, In(0, 1 << 24),
      "a covered object with fewer pixels left at its contact frame is dropped from the labels");
  t.Number(
      "occlusion/min_visible_share", [](O & o) -> auto& { return o.min_visible_share; }, In(0, 1),
      "... or with less than this share of its own mask left");
  t.Whole(
      "compression/level", [](O & o) -> auto& { return o.compression_level; }, In(0, 12),
      "deflate level of the frames, masks and audio --store full writes (0 stores raw)");
  t.Whole(
      "compression/delta_level", [](O & o) -> auto& { return o.delta_level; }, In(0, 12),
      "deflate level of the patches and sounds --store delta writes");
}

options::Table<O> MakeTable() {
  options::Table<O> t(kOptions, "avd-augment config (augment.json)",
                      "https://fbdepth.example/schemas/augment-config.schema.json");
  PlacementKnobs(t);
  SoundKnobs(t);
  return t;
}
}  // namespace

const options::Table<AugmentOptions>& AugmentOptionTable() {
  static const options::Table<AugmentOptions> t = MakeTable();
  return t;
}

const char* StoreName(Store s) { return s == Store::kFull ? "full" : "delta"; }

void ApplyAugmentConfig(const json& config, AugmentOptions* o) {
  AugmentOptionTable().Apply(config, o, "augment config");
  o->store = o->store_name == "full" ? Store::kFull : Store::kDelta;
}

json AugmentConfigJson(const AugmentOptions& o) {
  AugmentOptions copy = o;
  copy.store_name = StoreName(o.store);
  return AugmentOptionTable().ToJson(copy);
}

void AugmentOptions::Check() const {
  AugmentOptions copy = *this;
  copy.store_name = StoreName(store);
  AugmentOptionTable().Check(copy);
  auto usage = [](const std::string& m) { throw Error(kOptions, m, ErrorKind::kUsage); };
  if (dataset.empty()) usage("--dataset is required");
  if (out.empty()) usage("--out is required");
  if (count < 1) usage(StrCat("--count must be at least 1, not ", count));
  if (events_min > events_max)
    usage(StrCat("events: min ", events_min, " is more than max ", events_max));
  if (events_min < 2)
    usage(StrCat("events: min ", events_min, ": a multi-collision sequence has at least 2"));
  if (dx_min_px > dx_max_px || dy_min_px > dy_max_px || scale_min > scale_max ||
      rerange_min > rerange_max)
    usage("placement: each [min, max] must have min <= max");
  if (jobs < 0) usage(StrCat("--jobs must be 0 (one per core) or more, not ", jobs));
  if (shard_count < 0 || shard_index < 0 || (shard_count > 0 && shard_index > shard_count) ||
      (shard_count > 0) != (shard_index > 0))
    usage(StrCat("--shard ", shard_index, "/", shard_count, ": needs 1 <= K <= N"));
}

}  // namespace avd::augment
