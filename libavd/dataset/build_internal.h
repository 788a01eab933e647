// Internal to the build (libavd/dataset/build*.cc, not installed API): the plan of raw sequences
// and the per-clip entry, shared by its stages. build_plan.cc resolves every clip of every session
// (anchor, geometry, split, ZED baseline); build_entry.cc decodes a clip into its cached entry;
// build.cc assembles entries into the split files (Build, MergeShards); build_config.cc maps
// build.json onto BuildOptions.
#pragma once

#include <deque>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "libavd/dataset/build.h"
#include "libavd/dataset/manifest.h"
#include "libavd/dataset/split.h"
#include "libavd/media/types.h"

namespace avd::dataset::build_detail {
using nlohmann::json;

inline constexpr const char* kComponent = "dataset.build";

// ----------------------------------------------------------------------------------------
// Plan: every raw sequence of every session, with its split and ground truth.

// A long recording cut into takes (ClipSpec::takes): what its sequences share, made once by
// whichever of them needs it first (a 10-minute recording is hashed and its soundtrack decoded
// once, not once a take).
// Work done once, by whichever caller comes first while the others wait; its error, if it threw,
// is every caller's (std::call_once after a throw can leave the next caller waiting for ever
// under libstdc++: GCC PR 66146).
class Once {
 public:
  void Run(const std::function<void()>& work);

 private:
  std::mutex mu_;
  bool done_ = false;
  std::exception_ptr error_;
};

// The take audio file's layout (build_recording.cc); in its key and its takes' entry keys.
inline constexpr int kTakeAudioFormat = 2;  // 2: each take's own decode damage

struct Recording {
  const ClipSpec* clip = nullptr;  // the recording's own spec, with every take
  Once hashed;
  std::string sha256;
  Once sliced;
  std::filesystem::path audio;  // the cache file of every take's audio (build_entry.cc)
  Once scanned;
  std::shared_ptr<const std::vector<media::FrameTimestamp>> timestamps;  // every frame's PTS
};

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
  // A take of a long recording: its window (clip is then the take's own spec: its object,
  // material, anchor and pixel), its truth (masks file, frames) and the shared recording.
  const TakeSpec* take = nullptr;
  const json* truth_take = nullptr;
  Recording* recording = nullptr;
};

struct Plan {
  std::vector<Session> sessions;
  std::vector<Seq> seqs;
  std::deque<ClipSpec> take_clips;  // each take's own spec (Seq::clip); a deque keeps them put
  std::deque<Recording> recordings;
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
// The SHA-256 of q's source file (a long recording's once for all its takes).
std::string SourceSha256(Seq& q);
// A take's recording: its soundtrack decoded once into the cache, every take's slice in it
// (reused while intact); sets q.recording->audio.
void SliceRecordingAudio(Seq& q, const std::filesystem::path& cache, const BuildOptions& o);
// The take's audio (mono, the build's rate, t0_s on the recording's clock) and the soundtrack's
// decode damage.
media::AudioBuffer ReadTakeAudio(const Seq& q, media::DecodeDamage* damage);

// The recording's frame timestamps, scanned once for all its takes' readers.
std::shared_ptr<const std::vector<media::FrameTimestamp>> RecordingTimestamps(Seq& q);

// A cache file's hash recorded beside it once complete; the recorded hash of one still intact
// (empty: none to reuse, it is written again).
std::string RecordEntryHash(const std::filesystem::path& entry);
std::string IntactEntry(const std::filesystem::path& entry);

json ProcessClip(Seq& q, const std::filesystem::path& cache, const BuildOptions& o,
                 int decoder_threads, std::filesystem::path* entry_out, bool* reused);

}  // namespace avd::dataset::build_detail
