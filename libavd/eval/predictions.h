// predictions.jsonl (schemas/predictions.schema.json): one predicted event a line, from our
// pipeline or any other model.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace avd::eval {

struct Prediction {
  std::string sequence;
  double range_m = 0;
  double depth_m = std::numeric_limits<double>::quiet_NaN();
  double t_video_s = std::numeric_limits<double>::quiet_NaN();
  double t_audio_s = std::numeric_limits<double>::quiet_NaN();
  int frame_e = -1, frame_s = -1;
  cv::Rect bbox;
  cv::Mat mask;  // 0/255, empty when none
  double confidence = 1.0;
  std::string method = "fbdepth";
  double fps = 0;
  std::string interp;
  double t_hw_s = std::numeric_limits<double>::quiet_NaN();
  double drift_s = 0;  // of t_hw_s: the audio clock's drift term (pipeline::Event::drift_s)
  int line = 0;        // where it was read

  nlohmann::json ToJson() const;
};

// Reads and validates every line; the first bad line is an Error naming the file, the line and
// the JSON path ("P.jsonl: line 17: range_m: ...").
std::vector<Prediction> ReadPredictions(const std::filesystem::path& path);
void WritePredictions(const std::filesystem::path& path,
                      const std::vector<Prediction>& predictions);

// COCO RLE <-> 0/255 masks.
nlohmann::json MaskToRle(const cv::Mat& mask);
cv::Mat RleToMask(const nlohmann::json& rle);

}  // namespace avd::eval
