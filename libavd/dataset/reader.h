// Reading the AVD dataset back (docs/dataset.md): what avd-eval and the tests need. Frames are
// inflated chunk by chunk with libdeflate (several times faster than HDF5's zlib path).
#pragma once

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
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
  std::vector<EventRecord> Events() const;

 private:
  std::filesystem::path path_;
  h5::Handle file_;
  std::vector<std::string> ids_;
};

}  // namespace avd::dataset
