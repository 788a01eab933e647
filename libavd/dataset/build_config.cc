// build.json (docs/dataset.md, "build.json") onto BuildOptions and back, and their checks.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "libavd/core/error.h"
#include "libavd/core/hash.h"
#include "libavd/core/json.h"
#include "libavd/core/log.h"
#include "libavd/core/options.h"
#include "libavd/core/paths.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/build_internal.h"

namespace avd::dataset {
using build_detail::kComponent;
using nlohmann::json;

const options::Table<BuildOptions>& BuildOptionTable() {
  using O = BuildOptions;
  using options::Above;
  using options::In;
  static const options::Table<BuildOptions> table = [] {
    options::Table<BuildOptions> t(kComponent, "avd-build --config file; every key optional",
                                   "https://fbdepth.example/schemas/build-config.schema.json");
    t.Whole(
        "seed", [](O & o) -> auto& { return o.split.seed; },
        In(0, std::numeric_limits<int64_t>::max()), "split seed");
    t.Number(
        "split/train", [](O & o) -> auto& { return o.split.train; }, In(0, 1),
        "share of the sequences (or groups) in train");
    t.Number(
        "split/val", [](O & o) -> auto& { return o.split.val; }, In(0, 1), "share in val");
    t.Number(
        "split/test", [](O & o) -> auto& { return o.split.test; }, In(0, 1), "share in test");
    t.Enum(
        "split/by", [](O & o) -> auto& { return o.split.by; }, {"sequence", "object", "session"},
        ParseSplitBy, SplitByName, "what stays together in one split (--split-by)");
    t.List(
        "bins_m", [](O & o) -> auto& { return o.bins_m; },
        options::NumberSchema(Above(0, 10000), false), 1, 100,
        "distance bin edges in metres, ascending: the split is stratified by them");
    t.Custom(
        "frames/crop", options::ArraySchema(options::NumberSchema(In(0, 16384), true), 2, 2),
        [](const json& j, O& o) {
          o.frames.crop_width = j[0];
          o.frames.crop_height = j[1];
        },
        [](const O& o) {
          return json::array({o.frames.crop_width, o.frames.crop_height});
        },
        "[width, height] in source pixels around the anchor; [0, 0] keeps whole frames");
    t.Number(
        "frames/anchor_y_frac", [](O & o) -> auto& { return o.frames.anchor_y_frac; }, In(0, 1),
        "where the anchor sits in the crop, from its top");
    t.Number(
        "frames/scale", [](O & o) -> auto& { return o.frames.scale; }, Above(0, 1),
        "resize factor after the crop");
    t.Number(
        "takes/cut_after_s", [](O & o) -> auto& { return o.cut_after_s; }, In(0, 1e6),
        "a recording longer than this (s) that lists no takes is cut into windows around its "
        "candidate sounds, one sequence each (0: never)");
    t.Whole(
        "audio/sample_rate_hz", [](O & o) -> auto& { return o.audio_rate_hz; }, In(8000, 192000),
        "audio resampled to this rate");
    t.Whole(
        "compression/level", [](O & o) -> auto& { return o.compression_level; }, In(0, 12),
        "deflate level of the HDF5 chunks (0 stores raw)");
    t.Number(
        "lidar/search_radius_m", [](O & o) -> auto& { return o.marker.search_radius_m; },
        Above(0, 100), "how far from the expected place the marker is looked for");
    t.Number(
        "lidar/min_reflectivity", [](O & o) -> auto& { return o.marker.min_reflectivity; },
        In(0, 255), "retro-reflective marker points are brighter than this");
    t.Number(
        "lidar/cluster_tolerance_m", [](O & o) -> auto& { return o.marker.cluster_tolerance_m; },
        Above(0, 10), "Euclidean clustering distance at 0 m");
    t.Number(
        "lidar/cluster_tolerance_per_m",
        [](O & o) -> auto& { return o.marker.cluster_tolerance_per_m; }, In(0, 1),
        "... growing by this much per metre of range");
    t.Whole(
        "lidar/min_points", [](O & o) -> auto& { return o.marker.min_points; }, In(1, 1000000),
        "points a marker cluster needs");
    t.Whole(
        "zed/window_px", [](O & o) -> auto& { return o.zed_window_px; }, In(0, 50),
        "half-size of the window the ZED depth is read over");
    t.Whole(
        "decode/max_errors", [](O & o) -> auto& { return o.max_decode_errors; }, In(0, 1000000),
        "decoder-damaged frames and refused packets a clip may have before it is rejected "
        "(default 0)");
    t.Bool(
        "masks/segment", [](O & o) -> auto& { return o.segment; },
        "clips whose truth has no masks (real recordings) get the pipeline's segmentation of "
        "their object: a mask per frame and its collisions' estimated times (default true)");
    return t;
  }();
  return table;
}

void BuildOptions::Check() const {
  CheckOption(!sessions.empty(), kComponent, "at least one --session is needed");
  CheckOption(!out.empty(), kComponent, "--out is required");
  BuildOptionTable().Check(*this);
  split.Check();
  CheckOption(RangeBins::Valid(bins_m), kComponent,
              "bins_m must be finite, ascending edges in metres");
  CheckOption(frames.crop_width % 2 == 0 && frames.crop_height % 2 == 0, kComponent,
              "frames.crop must be even");
  marker.Check();
  CheckOption(jobs >= 0, kComponent, "jobs must be >= 0");
  CheckOption(shard_count == 0 || (shard_index >= 1 && shard_index <= shard_count), kComponent,
              "--shard K/N needs 1 <= K <= N");
}

void ApplyBuildConfig(const json& cfg, BuildOptions* o) {
  BuildOptionTable().Apply(cfg, o, "build config");
}

json BuildConfigJson(const BuildOptions& o) { return BuildOptionTable().ToJson(o); }

json BuildReport::ToJson() const {
  json rej = json::array();
  for (const Rejected& r : rejected)
    rej.push_back(
        {{"session", r.session}, {"clip", r.clip}, {"path", r.path}, {"reason", r.reason}});
  return {{"out", out.string()},
          {"shard", shard},
          {"sequences", sequences},
          {"train", train},
          {"val", val},
          {"test", test},
          {"events", events},
          {"estimated_events", estimated_events},
          {"reused", reused},
          {"rejected", rej},
          {"seconds", seconds}};
}

}  // namespace avd::dataset
