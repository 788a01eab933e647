// avd-build: raw sessions → the AVD dataset (design §5): per-sequence frames, PTS, audio and
// masks in {train,val,test}.h5, lidar/ZED ground truth, leakage-free splits, dataset.json.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/core/options.h"
#include "libavd/core/output.h"
#include "libavd/dataset/event_record.h"
#include "libavd/dataset/split.h"
#include "libavd/lidar/marker.h"

namespace avd::dataset {

struct FrameOptions {
  // Crop around the anchor (the collision happens there): width x height at full resolution;
  // 0 x 0 keeps the whole frame. 224 x 224 is ResNet-18's input (the paper's RGB-F features,
  // §IV-D) and holds a 36 px object with ±90 px of motion around the contact. The anchor sits at
  // anchor_y_frac of the crop's height, since objects fall into it from above.
  int crop_width = 224;
  int crop_height = 224;
  double anchor_y_frac = 0.7;
  double scale = 1.0;  // after cropping
};

// A clip whose truth has no masks (a real recording) gets its object's mask in every frame and
// its collisions from a labeller (docs/dataset.md, "Masks of real recordings"): cut-and-paste,
// pairs and training need both (paper §V). It sees the frames as the dataset stores them (after
// the crop and scale). The tools give the pipeline's segmentation (pipeline/segment.h): the
// dataset knows no timing algorithm (design §2).
struct LabelInput {
  const std::vector<cv::Mat>& frames;  // RGB, the sequence's pixels
  const std::vector<double>& pts_s;
  const std::vector<float>& audio;  // mono
  int audio_rate = 48000;
  double audio_t0_s = 0;
  double temperature_c = 20;
  double range_m = 0;  // the lidar's (NaN when the anchor has none)
  std::string device, material;
};
struct ObjectLabels {
  std::vector<cv::Mat> masks;  // one per frame (CV_8U 0/1; empty where the object is not seen)
  // Its collisions: times, frames and box (truth = false: estimates); the build adds the
  // sequence's range, depth, material and object.
  std::vector<EventRecord> events;
  int dropped_events = 0;  // collisions found on other things
};
struct ObjectLabeller {
  std::string name;  // recorded as the sequences' mask_source; with `version`, in the cache key
  std::string version;
  std::function<ObjectLabels(const LabelInput&)> label;
  explicit operator bool() const { return static_cast<bool>(label); }
};

// Cuts a long recording that lists no takes (a real one nobody marked) into windows around its
// candidate events (docs/dataset.md, "Long recordings"): the tools give the pipeline's stream
// planner (pipeline/stream.h), which finds from the soundtrack alone the frames in which each
// sound's sight can lie. Windows in time order, [t_from_s, t_to_s] on the video clock.
struct RecordingCutter {
  std::string name;  // with `version`, in the plan's key
  std::string version;
  std::function<std::vector<std::pair<double, double>>(const std::filesystem::path& clip,
                                                       double temperature_c)>
      cut;
  explicit operator bool() const { return static_cast<bool>(cut); }
};

struct BuildOptions {
  std::vector<std::filesystem::path> sessions;
  std::filesystem::path out;
  SplitOptions split;
  std::vector<double> bins_m = {10, 30};
  FrameOptions frames;
  int audio_rate_hz = 48000;
  int compression_level = 1;  // deflate 1-12 (libdeflate); 0 stores raw
  lidar::MarkerOptions marker;
  int zed_window_px = 2;
  std::filesystem::path cache_dir;  // default: <out>.cache
  // Other files the run reads (the --config file): the output never lies over them either.
  std::vector<std::filesystem::path> also_read;
  // Frames the decoder reported damaged (concealed macroblocks, a packet it could not decode)
  // that a clip may have before it is rejected: such frames hold invented pixels, and a contact
  // timed on them is wrong. 0: any damage rejects the clip.
  int max_decode_errors = 0;
  // Masks and events for clips without truth masks from `labeller` (build.json masks.segment);
  // without a labeller such clips have neither.
  bool segment = true;
  ObjectLabeller labeller;
  // A clip longer than this (its frames' span) that lists no takes is cut by `cutter`, each
  // window a take (w000, w001, ...): a recording of minutes is never one sequence of 100K
  // frames. 0: never cut.
  double cut_after_s = 20;
  RecordingCutter cutter;
  bool use_cache = true;
  bool strict = false;
  int jobs = 0;         // clips at once; 0 = one per core
  int shard_index = 0;  // 1-based K of --shard K/N; 0 = no sharding
  int shard_count = 0;
  bool progress = true;
  void Check() const;
};

// The one declaration of the build.json knobs (core/options.h): key, range, doc, default.
const options::Table<BuildOptions>& BuildOptionTable();
// Sets the options a build.json names (schemas/build-config.schema.json).
void ApplyBuildConfig(const nlohmann::json& config, BuildOptions* options);
// The effective configuration, as dataset.json records it.
nlohmann::json BuildConfigJson(const BuildOptions& options);

struct Rejected {
  std::string session;
  std::string clip;
  std::string path;
  std::string reason;
};

// A ZED baseline the manifest asks for but the build could not have (a missing or 8-bit depth
// file, a pixel outside the map, no valid depth there): listed in dataset.json as zed_missing.
struct ZedMissing {
  std::string sequence;
  std::string path;
  std::string reason;
};

struct BuildReport {
  std::filesystem::path out;
  int sequences = 0;
  int train = 0, val = 0, test = 0;
  int events = 0;
  int estimated_events = 0;  // of `events`: the labeller's (real recordings), not exact truth
  int reused = 0;            // clips taken from the cache
  std::vector<Rejected> rejected;
  std::vector<ZedMissing> zed_missing;
  double seconds = 0;
  bool shard = false;
  int ExitCode() const { return rejected.empty() ? 0 : 3; }
  nlohmann::json ToJson() const;
};

// What a dataset folder and a shard folder are recognised by (core/output.h): only these are
// ever replaced by a build or a merge.
const OutputKind& DatasetOutputKind();
const OutputKind& ShardOutputKind();

// Builds the dataset (or, with a shard, one slice of it into `out`).
BuildReport Build(const BuildOptions& options);
// Joins shard folders into the dataset one unsharded build gives.
BuildReport MergeShards(const std::vector<std::filesystem::path>& shards,
                        const std::filesystem::path& out, bool progress = true);

}  // namespace avd::dataset
