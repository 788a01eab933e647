// Internal to the build (libavd/dataset/build*.cc, not installed API): the plan of raw sequences
// and the per-clip entry, shared by its stages. build_plan.cc resolves every clip of every session
// (anchor, geometry, split, ZED baseline); build_entry.cc decodes a clip into its cached entry;
// build.cc assembles entries into the split files (Build, MergeShards); build_config.cc maps
// build.json onto BuildOptions.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/dataset/build.h"
#include "libavd/dataset/manifest.h"
#include "libavd/dataset/split.h"

namespace avd::dataset::build_detail {
using nlohmann::json;

inline constexpr const char* kComponent = "dataset.build";

// ----------------------------------------------------------------------------------------
// Plan: every raw sequence of every session, with its split and ground truth.

struct Seq {
  size_t order = 0;  // global position: sessions in the given order, clips in manifest order
  std::string id;
  const Session* session = nullptr;
  const ClipSpec* clip = nullptr;
  Split split = Split::kTrain;
  std::string bin;
  json attrs = json::object();  // written on /sequences/<id>
  json events = json::array();
  std::string geometry_error;  // non-empty: the clip is rejected
  std::string zed_missing;     // why the ZED baseline the manifest asks for could not be had
  const json* truth_clip = nullptr;
};

struct Plan {
  std::vector<Session> sessions;
  std::vector<Seq> seqs;
  std::string key;  // identifies sessions + config, so shards of different builds never mix
  json sources = json::array();
};

Plan MakePlan(const BuildOptions& o);

// The stereo baseline of one clip into q's attributes (or q->zed_missing with the reason).
void ZedBaseline(const Session& s, const ClipSpec& c, const BuildOptions& o, Seq* q);

// ----------------------------------------------------------------------------------------
// Entries: the decoded media of one clip, cached by content.

// The decoded entry of one clip (reused from `cache` when intact) and what the dataset records
// of it; throws avd::Error with the reason the clip is rejected.
json ProcessClip(Seq& q, const std::filesystem::path& cache, const BuildOptions& o,
                 int decoder_threads, std::filesystem::path* entry_out, bool* reused);

}  // namespace avd::dataset::build_detail
