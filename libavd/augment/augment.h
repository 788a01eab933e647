// avd-augment: multi-collision sequences cut and pasted from an AVD dataset (paper §V, "AVD
// Dataset"; docs/augment.md). Each augmented sequence takes a base sequence and pastes into it the
// moving object of one or more source sequences of the same split (its pixels under its mask over
// its whole window) together with each of its impact sounds, shifted by exactly the frames the
// object was shifted, so every pasted event keeps its own light-to-sound delay.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/core/options.h"
#include "libavd/core/output.h"

namespace avd::augment {

enum class Store { kDelta, kFull };

struct AugmentOptions {
  std::filesystem::path dataset;  // the source dataset (avd-build's)
  std::filesystem::path out;
  int count = 0;  // augmented sequences, over the splits in proportion to their sequences
  uint64_t seed = 0;
  int events_min = 2, events_max = 4;  // events per augmented sequence (base and pasted)
  Store store = Store::kDelta;
  std::string store_name = "delta";  // the table's view of `store` (augment_options.cc)
  // Placement, drawn once per pasted object and applied to every frame and to its audio.
  double dx_min_px = -60, dx_max_px = 60;  // shift of the object in the frame
  double dy_min_px = -16, dy_max_px = 16;
  double scale_min = 1, scale_max = 1;  // [0.8, 1.25] jitters the size
  int margin_frames = 24;               // contacts stay this many frames inside the sequence
  // and come at least this long after its first frame: recordings start before the throw, and
  // the pipeline takes its background from the first frames (paper §IV-A).
  double lead_in_s = 0.3;
  // Every frame of a pasted object keeps its source's time to this: the sequence's PTS minus the
  // source's is the same, within it, in every frame the object is in. Frames whose steps
  // alternate (240 fps in 1/600 s ticks: 5.00 and 3.33 ms) then take only the shifts that keep
  // the pattern; an odd shift would move every other frame of the object 0.83 ms off its time
  // and its contact with them (the pipeline's contact times of such pastes: +0.47 ms mean).
  // 1: any whole-frame shift.
  double max_pts_jitter_s = 5e-5;
  double min_gap_s = 0.030;  // between any two impacts (sound and contact) of a sequence
  // Between a pasted object's box and every other object's, in every frame both are in (the
  // larger of the gaps across and up and down; negative: they may overlap by that much). Objects
  // that touch in the image are one blob to a segmentation by background (the classical
  // pipeline's, paper §IV-A); -4096 lets them overlap anywhere (occlusions).
  double min_gap_px = 4;
  // A pasted impact's sound keeps the place among the sequence's sounds that its contact has
  // among the contacts: which light goes with which sound is then told by time (a nearer object
  // that lands later but is heard first needs a model that knows what it sees, paper §IV-A).
  bool keep_order = true;
  int feather_px = 0;  // 0: hard mask; else alpha ramps over this many pixels inside it
  // --rerange: each pasted object moved to k × its range, k drawn log-uniformly in
  // [rerange_min, rerange_max]: its sounds come (k − 1)·range/v later and 1/k as loud, its image
  // is scaled by 1/k (on top of the size jitter), its range and depth are k times.
  bool rerange = false;
  // --base-air: a pasted sound travels through the base's air: its delay becomes its range over
  // the speed of sound at the base's temperature (it changes by range·(1/v_base − 1/v_source)),
  // and its label takes the base's temperature. By default it keeps its source's delay, heard
  // through the source's air: a pipeline that times a sequence with one air temperature (the
  // base's) then puts it v_base/v_source − 1 off (0.18 % per °C).
  bool base_air = false;
  double rerange_min = 0.67, rerange_max = 1.5;
  // The source's impact audio: from fade_in_s before its onset to its decay (the envelope back
  // under decay_ratio × the background RMS before the onset), within [min_sound_s, max_sound_s]
  // and never into the source's next impact; faded in and out. Short before an exact (truth)
  // onset: the source's noise faded in ahead of it lies on the base's, and a 2 ms ramp of it made
  // the onset detector pick pasted sounds about 1 ms early (+0.14 ms mean |error|; 0.5 ms:
  // none). Longer before an estimated one (a real recording's, the pipeline's: it may be late),
  // so that the cut does not lose the impact's first instants.
  double fade_in_s = 0.0005, fade_in_estimated_s = 0.002, fade_out_s = 0.005;
  double FadeIn(bool truth_onset) const { return truth_onset ? fade_in_s : fade_in_estimated_s; }
  double min_sound_s = 0.03, max_sound_s = 0.4;
  double decay_ratio = 2.0;
  // An object left with fewer pixels (or a smaller share of its own) at its contact frame once
  // later objects cover it is dropped from the labels.
  int min_visible_px = 300;
  double min_visible_share = 0.2;
  int compression_level = 1;  // --store full: as avd-build's frames
  int delta_level = 6;        // --store delta: patches and sounds are small; deflate them harder
  std::vector<std::filesystem::path> also_read;  // the --config file
  int jobs = 0;
  int shard_index = 0;  // 1-based K of --shard K/N; 0 = no sharding
  int shard_count = 0;
  bool progress = true;
  void Check() const;
};

// The one declaration of augment.json's knobs (schemas/augment-config.schema.json).
const options::Table<AugmentOptions>& AugmentOptionTable();
void ApplyAugmentConfig(const nlohmann::json& config, AugmentOptions* options);
nlohmann::json AugmentConfigJson(const AugmentOptions& options);
const char* StoreName(Store s);

struct AugmentReport {
  std::filesystem::path out;
  std::map<std::string, int> sequences;  // per split
  int events = 0;
  int dropped_occluded = 0;
  std::map<int, int> events_histogram;  // events per sequence -> sequences
  double seconds = 0;
  uint64_t bytes = 0;  // of the split files written
  bool shard = false;  // a shard folder was written (entries and shard.json)
  nlohmann::json ToJson() const;
};

// What an augmented dataset folder and a shard folder are recognised by: only such folders are
// ever replaced.
const OutputKind& AugmentOutputKind();
const OutputKind& AugmentShardOutputKind();

// The augmented dataset, or with a shard (options.shard_count > 0) one slice of its sequences
// (every N-th in the output order) into a shard folder.
AugmentReport Augment(const AugmentOptions& options);
// Joins the shard folders of one run into the dataset the unsharded run gives, byte for byte.
AugmentReport MergeAugmentShards(const std::vector<std::filesystem::path>& shards,
                                 const std::filesystem::path& out, bool progress = true);

}  // namespace avd::augment
