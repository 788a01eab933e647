#include "libavd/eval/predictions.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/paths.h"
#include "libavd/core/rle.h"

namespace avd::eval {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "eval.predictions";
}

json MaskToRle(const cv::Mat& mask) {
  const std::vector<int64_t> counts =
      RleEncode(mask.rows, mask.cols, [&](int y, int x) { return mask.at<uint8_t>(y, x) != 0; });
  return {{"size", {mask.rows, mask.cols}}, {"counts", counts}};
}

cv::Mat RleToMask(const json& rle) {
  const int h = rle["size"][0], w = rle["size"][1];
  cv::Mat m = cv::Mat::zeros(h, w, CV_8U);
  RleForEachSet(rle["counts"].get<std::vector<int64_t>>(), h, w,
                [&](int y, int x) { m.at<uint8_t>(y, x) = 255; });
  return m;
}

json Prediction::ToJson() const {
  json j = {
      {"sequence", sequence}, {"range_m", range_m}, {"confidence", confidence}, {"method", method}};
  if (std::isfinite(depth_m)) j["depth_m"] = depth_m;
  if (std::isfinite(t_video_s)) j["t_video_s"] = t_video_s;
  if (std::isfinite(t_audio_s)) j["t_audio_s"] = t_audio_s;
  if (frame_e >= 0) j["frame_e"] = frame_e;
  if (frame_s >= 0) j["frame_s"] = frame_s;
  if (bbox.area() > 0) j["bbox"] = {bbox.x, bbox.y, bbox.width, bbox.height};
  if (!mask.empty()) j["mask"] = MaskToRle(mask);
  if (fps > 0) j["fps"] = fps;
  if (!interp.empty()) j["interp"] = interp;
  if (std::isfinite(t_hw_s)) j["t_hw_s"] = t_hw_s;
  if (drift_s != 0) j["drift_s"] = drift_s;
  return j;
}

std::vector<Prediction> ReadPredictions(const std::filesystem::path& path) {
  CheckRegularFile(path, kComponent);  // a folder would read as an empty file, a FIFO would hang
  std::ifstream in(path);
  if (!in) throw Error(kComponent, StrCat(path.string(), ": cannot open"));
  const avd::json::CompiledSchema schema(avd::json::Schema("predictions"));
  std::vector<Prediction> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::string where = StrCat(path.string(), ": line ", no);
    json j;
    try {
      j = avd::json::Parse(line, where);
    } catch (const Error& e) {
      throw Error(kComponent, e.message());
    }
    const auto v = schema.Check(j);
    if (!v.empty()) {
      throw Error(kComponent,
                  StrCat(where, ": ", v[0].path.empty() ? "(root)" : v[0].path, ": ", v[0].reason));
    }
    Prediction p;
    p.line = no;
    p.sequence = j["sequence"];
    p.range_m = j["range_m"];
    p.depth_m = j.value("depth_m", p.depth_m);
    p.t_video_s = j.value("t_video_s", p.t_video_s);
    p.t_audio_s = j.value("t_audio_s", p.t_audio_s);
    p.frame_e = j.value("frame_e", -1);
    p.frame_s = j.value("frame_s", -1);
    if (j.contains("bbox"))
      p.bbox = cv::Rect(j["bbox"][0], j["bbox"][1], j["bbox"][2], j["bbox"][3]);
    if (j.contains("mask")) {
      // The schema bounds each side to 16384 and each run to 2^28: no product or sum overflows.
      const int64_t h = j["mask"]["size"][0], w = j["mask"]["size"][1];
      int64_t sum = 0;
      for (const json& c : j["mask"]["counts"]) {
        sum += c.get<int64_t>();
        if (sum > h * w) break;
      }
      if (h * w > (int64_t{1} << 28) || sum != h * w) {
        throw Error(kComponent, StrCat(where, ": mask/counts: the runs cover ", sum,
                                       " pixels but mask/size is ", h, "x", w));
      }
      p.mask = RleToMask(j["mask"]);
    }
    p.confidence = j.value("confidence", 1.0);
    p.method = j.value("method", std::string("fbdepth"));
    p.fps = j.value("fps", 0.0);
    p.interp = j.value("interp", std::string());
    p.t_hw_s = j.value("t_hw_s", p.t_hw_s);
    p.drift_s = j.value("drift_s", 0.0);
    out.push_back(std::move(p));
  }
  return out;
}

void WritePredictions(const std::filesystem::path& path, const std::vector<Prediction>& ps) {
  std::string text;
  for (const Prediction& p : ps) text += p.ToJson().dump() + "\n";
  WriteFileAtomic(path, text);
}

}  // namespace avd::eval
