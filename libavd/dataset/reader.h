// Reading the AVD dataset back (docs/dataset.md): what avd-eval and the tests need. Frames are
// inflated chunk by chunk with libdeflate (several times faster than HDF5's zlib path).
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <set>
#include <string>
#include <vector>

#include "libavd/dataset/event_record.h"
#include "libavd/dataset/h5.h"

namespace avd::dataset {

struct SequenceData {
  std::string id;
  nlohmann::json attrs;             // every attribute of /sequences/<id>
  std::vector<cv::Mat> frames_rgb;  // CV_8UC3, RGB as stored
  std::vector<double> pts_s;
  std::vector<float> audio;
  double audio_t0_s = 0;
  int audio_rate = 0;
  std::vector<cv::Mat> masks;  // CV_8U 0/1, empty when the dataset has none
};

// Reads one split file. A delta sequence (attribute store = "delta", written by avd-augment:
// dataset/delta.h) is composed on read from its base sequence, which is opened from the file its
// `base_file` names (relative to this file's folder) and checked against `base_sha256` once per
// reader; every method then gives what a full copy would hold, byte for byte.
class SplitReader {
 public:
  SplitReader(const std::filesystem::path& dataset_dir, const std::string& split);
  const std::vector<std::string>& ids() const { return ids_; }
  const std::filesystem::path& path() const { return path_; }
  // One sequence, whole (frames, audio and masks as asked).
  SequenceData Read(const std::string& id, bool frames = true, bool masks = true) const;
  // Only the attributes (cheap).
  nlohmann::json Attrs(const std::string& id) const;
  // Only the frame PTS.
  std::vector<double> Pts(const std::string& id) const;
  // The masks of frames [first, last] that the sequence has (CV_8U 0/1), by frame index; none
  // when the dataset has no masks. Reads only those frames.
  std::map<int, cv::Mat> Masks(const std::string& id, int first, int last) const;
  // The RGB frames [first, last] (CV_8UC3), by frame index; reads only those frames (of a delta
  // sequence: those of its base, composed).
  std::map<int, cv::Mat> Frames(const std::string& id, int first, int last) const;
  // The audio between two times of its clock (clamped to the track; of a delta sequence: its
  // composed audio), without reading the track whole: only the chunks that hold it.
  struct AudioSpan {
    std::vector<float> samples;
    double t0_s = 0;  // the time of samples[0]
    int rate = 0;
  };
  AudioSpan Audio(const std::string& id, double from_s, double to_s) const;
  std::vector<EventRecord> Events() const;
  // The file attributes' "format" and "split" were checked on open; this is "delta" or "full".
  bool IsDelta(const std::string& id) const;
  // The content hash a delta records of its base (dataset/delta.h SequenceContentSha256).
  std::string ContentSha256(const std::string& id) const;

 private:
  struct Base {
    const SplitReader* reader;
    std::string id;
  };
  // The base of delta sequence `id` (attributes `attrs`), opened once and checked once.
  Base BaseOf(const std::string& id, const nlohmann::json& attrs) const;
  void ComposeDelta(const Base& b, hid_t group, const std::string& where, bool frames, bool masks,
                    SequenceData* s) const;

  std::filesystem::path path_;
  h5::Handle file_;
  std::vector<std::string> ids_;
  mutable std::mutex bases_mu_;
  mutable std::map<std::filesystem::path, std::unique_ptr<SplitReader>> bases_;
  mutable std::set<std::string> verified_;  // base file + id whose content hash matched
};

}  // namespace avd::dataset
