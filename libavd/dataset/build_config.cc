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
#include "libavd/core/paths.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/build_internal.h"

namespace avd::dataset {
using build_detail::FrameOptionsJson;
using build_detail::kComponent;
using nlohmann::json;

void BuildOptions::Check() const {
  CheckOption(!sessions.empty(), kComponent, "at least one --session is needed");
  CheckOption(!out.empty(), kComponent, "--out is required");
  split.Check();
  CheckOption(RangeBins::Valid(bins_m), kComponent,
              "bins_m must be finite, ascending edges in metres");
  CheckOption(frames.crop_width >= 0 && frames.crop_height >= 0 && frames.crop_width % 2 == 0 &&
                  frames.crop_height % 2 == 0,
              kComponent, "frames.crop must be even and >= 0");
  CheckOption(frames.anchor_y_frac >= 0 && frames.anchor_y_frac <= 1, kComponent,
              "frames.anchor_y_frac must lie in [0, 1]");
  CheckOption(frames.scale > 0 && frames.scale <= 1, kComponent, "frames.scale must lie in (0, 1]");
  CheckOption(audio_rate_hz >= 8000 && audio_rate_hz <= 192000, kComponent,
              "audio.sample_rate_hz must lie in [8000, 192000]");
  CheckOption(compression_level >= 0 && compression_level <= 12, kComponent,
              "compression.level must lie in [0, 12]");
  marker.Check();
  CheckOption(zed_window_px >= 0 && zed_window_px <= 50, kComponent,
              "zed.window_px must lie in [0, 50]");
  CheckOption(jobs >= 0, kComponent, "jobs must be >= 0");
  CheckOption(max_decode_errors >= 0, kComponent, "decode.max_errors must be >= 0");
  CheckOption(shard_count == 0 || (shard_index >= 1 && shard_index <= shard_count), kComponent,
              "--shard K/N needs 1 <= K <= N");
}

void ApplyBuildConfig(const json& cfg, BuildOptions* o) {
  avd::json::Validate(cfg, avd::json::Schema("build-config"), "build config", ErrorKind::kUsage);
  if (cfg.contains("seed")) o->split.seed = cfg["seed"];
  if (cfg.contains("split")) {
    const json& s = cfg["split"];
    if (s.contains("train")) o->split.train = s["train"];
    if (s.contains("val")) o->split.val = s["val"];
    if (s.contains("test")) o->split.test = s["test"];
    if (s.contains("by")) o->split.by = ParseSplitBy(s["by"]);
  }
  if (cfg.contains("bins_m")) o->bins_m = cfg["bins_m"].get<std::vector<double>>();
  if (cfg.contains("frames")) {
    const json& f = cfg["frames"];
    if (f.contains("crop")) {
      o->frames.crop_width = f["crop"][0];
      o->frames.crop_height = f["crop"][1];
    }
    if (f.contains("anchor_y_frac")) o->frames.anchor_y_frac = f["anchor_y_frac"];
    if (f.contains("scale")) o->frames.scale = f["scale"];
  }
  if (cfg.contains("audio") && cfg["audio"].contains("sample_rate_hz"))
    o->audio_rate_hz = cfg["audio"]["sample_rate_hz"];
  if (cfg.contains("compression") && cfg["compression"].contains("level"))
    o->compression_level = cfg["compression"]["level"];
  if (cfg.contains("lidar")) {
    const json& l = cfg["lidar"];
    if (l.contains("search_radius_m")) o->marker.search_radius_m = l["search_radius_m"];
    if (l.contains("min_reflectivity")) o->marker.min_reflectivity = l["min_reflectivity"];
    if (l.contains("cluster_tolerance_m")) o->marker.cluster_tolerance_m = l["cluster_tolerance_m"];
    if (l.contains("cluster_tolerance_per_m"))
      o->marker.cluster_tolerance_per_m = l["cluster_tolerance_per_m"];
    if (l.contains("min_points")) o->marker.min_points = l["min_points"];
  }
  if (cfg.contains("zed") && cfg["zed"].contains("window_px"))
    o->zed_window_px = cfg["zed"]["window_px"];
  if (cfg.contains("decode") && cfg["decode"].contains("max_errors"))
    o->max_decode_errors = cfg["decode"]["max_errors"];
}

json BuildConfigJson(const BuildOptions& o) {
  return {{"seed", o.split.seed},
          {"split",
           {{"train", o.split.train},
            {"val", o.split.val},
            {"test", o.split.test},
            {"by", SplitByName(o.split.by)}}},
          {"bins_m", o.bins_m},
          {"frames", FrameOptionsJson(o.frames)},
          {"audio", {{"sample_rate_hz", o.audio_rate_hz}}},
          {"compression", {{"level", o.compression_level}}},
          {"lidar",
           {{"search_radius_m", o.marker.search_radius_m},
            {"min_reflectivity", o.marker.min_reflectivity},
            {"cluster_tolerance_m", o.marker.cluster_tolerance_m},
            {"cluster_tolerance_per_m", o.marker.cluster_tolerance_per_m},
            {"min_points", o.marker.min_points}}},
          {"zed", {{"window_px", o.zed_window_px}}},
          {"decode", {{"max_errors", o.max_decode_errors}}}};
}

json BuildReport::ToJson() const {
  json rej = json::array();
  for (const Rejected& r : rejected)
    rej.push_back(
        {{"session", r.session}, {"clip", r.clip}, {"path", r.path}, {"reason", r.reason}});
  return {{"out", out.string()}, {"shard", shard},    {"sequences", sequences}, {"train", train},
          {"val", val},          {"test", test},      {"events", events},       {"reused", reused},
          {"rejected", rej},     {"seconds", seconds}};
}

}  // namespace avd::dataset
