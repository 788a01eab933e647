// Learned models of FBDepth run with OpenCV DNN on the CPU (paper §IV-A MAVNet, §IV-D the depth
// regressor), trained by scripts/train-mavnet.py and scripts/train-depth.py. The tensor contract
// (names, shapes, normalisation, anchoring, units) is docs/models.md; scripts/avd/contract.py
// builds the same tensors in Python. A model is checked against it when it loads: a file with
// other inputs or outputs is refused naming what was expected and what it has.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "libavd/pipeline/sequence.h"

namespace avd::pipeline {

// -- the contract's constants (scripts/avd/contract.py)
namespace contract {
constexpr double kAudioRef = 1e-3;        // audio' = sign(x)·ln(1 + |x|/ref)/ln(1 + 1/ref)
constexpr double kFlowGapS = 1.0 / 60.0;  // flow from the frame this long before
constexpr float kFlowScalePx = 4.0F;      // flow is divided by this (model-size pixels)
constexpr int kDisPreset = 0;             // DIS ultrafast, on the model-size gray images
constexpr int kMavnetSize = 64;
constexpr int kMavnetAudioSamples = 3200;  // 66.7 ms at 48 kHz
constexpr int kDepthSize = 64;
constexpr int kDepthAudioSamples = 12288;  // 256 ms after the anchor
constexpr int kDepthPreSamples = 96;       // the window starts 2 ms before it
constexpr double kDepthCropGrow = 2.0;     // square crop: this times the box's larger side,
constexpr int kDepthCropMinPx = 32;        // at least this (sequence pixels)
constexpr int kAudioRate = 48000;
}  // namespace contract

// What an ONNX file declares: its graph inputs (initializers excluded) and outputs with their
// shapes (-1: a dimension without a fixed value), and its default-domain opset.
struct TensorSpec {
  std::string name;
  std::vector<int64_t> shape;
};
struct OnnxSignature {
  std::vector<TensorSpec> inputs, outputs;
  int64_t opset = 0;
};
// Reads the signature from the protobuf wire format (no protobuf library needed); a file that is
// not an ONNX model is an Error naming it and the byte offset.
OnnxSignature ReadOnnxSignature(const std::filesystem::path& path);
std::string ShapeText(const std::vector<int64_t>& shape);

// One ONNX network, run from any thread (each caller borrows its own cv::dnn::Net from a pool:
// a Net keeps per-forward state and is not safe to share).
class OnnxModel {
 public:
  // `required`/`optional` inputs and `outputs` as the contract has them; the file must declare
  // every required input, no input the contract does not know, and every output, each with
  // exactly these shapes.
  OnnxModel(const std::filesystem::path& path, const std::string& what,
            const std::vector<TensorSpec>& required, const std::vector<TensorSpec>& optional,
            const std::vector<TensorSpec>& outputs);
  ~OnnxModel();
  OnnxModel(const OnnxModel&) = delete;
  OnnxModel& operator=(const OnnxModel&) = delete;

  bool HasInput(const std::string& name) const;
  // Inputs by name (float32, the contract's shapes); the outputs in the contract's order.
  std::vector<cv::Mat> Run(const std::map<std::string, cv::Mat>& inputs) const;
  const std::filesystem::path& path() const { return path_; }
  const std::string& name() const { return name_; }  // the file's stem
  const OnnxSignature& signature() const { return sig_; }

 private:
  struct Pool;
  std::filesystem::path path_;
  std::string name_;
  OnnxSignature sig_;
  std::vector<std::string> output_names_;
  std::unique_ptr<Pool> pool_;
};

// -- inputs, built as scripts/avd/contract.py builds them
// sign(x)·ln(1 + |x|/kAudioRef)/ln(1 + 1/kAudioRef), float32 [1, 1, n] (zeros outside the audio).
cv::Mat CompressedAudio(const std::vector<float>& audio, int64_t start, int n);
// Frames between the two images of a flow channel at this frame interval (4 at 240 fps).
int FlowGapFrames(double frame_interval_s);
// [1, 3, S, S] RGB in 0..1 and [1, 2, S, S] DIS flow / kFlowScalePx of `rgb` (already S x S) from
// `prev_rgb`.
cv::Mat RgbBlob(const cv::Mat& rgb);
cv::Mat FlowBlob(const cv::Mat& prev_rgb, const cv::Mat& rgb);

// MAVNet (docs/models.md#mavnet): is the sound starting in this window the shown object's, and
// which pixels are it.
struct MavnetOutput {
  double relevance = 0;  // 0..1
  cv::Mat mask;          // CV_32F kMavnetSize², 0..1
};
// What a scan of a sequence finds: a run of windows (one every 1/low_fps s) the model rates
// relevant, i.e. that hold the onset of a shown object's impact, and the object at the best one.
struct ModelWindow {
  double t_s = 0;  // its first sample, audio clock (= its frame's PTS)
  int frame = -1;  // the last frame shown at its start
  double relevance = 0;
  cv::Mat mask;  // the model's mask, CV_32F kMavnetSize², 0..1
};
struct ModelEvent {
  double begin_s = 0, end_s = 0;  // audio clock: the first window's start, the last one's end
  double relevance = 0;           // the best window's
  std::vector<ModelWindow> windows;
  // The best of the windows whose audio holds `t_s` (the onset heard), or nullptr.
  const ModelWindow* WindowAt(double t_s, double window_s) const;
};

// A window's object at the frame's size: the largest blob of its mask over 0.5 (0/255), its
// centroid and box; false when the mask shows none.
bool ModelObject(const ModelWindow& w, cv::Size frame_size, cv::Mat* mask, cv::Point2d* centroid,
                 cv::Rect* box);

struct EventScanOptions {
  double low_fps = 60;      // a window starts at every n-th frame (the paper's low-fps pass)
  double threshold = 0.5;   // relevance of a relevant window
  int max_gap_windows = 1;  // a run bridges this many windows under the threshold
  void Check() const;
};

class EventModel {
 public:
  explicit EventModel(const std::filesystem::path& path);
  // frame: the last frame shown at the window's first sample; prev: FlowGapFrames() before it
  // (RGB, any size); the window: kMavnetAudioSamples raw samples from `audio_start`.
  MavnetOutput Run(const cv::Mat& frame_rgb, const cv::Mat& prev_rgb,
                   const std::vector<float>& audio, int64_t audio_start) const;
  // The tensors Run feeds the network (for tests against scripts/avd/contract.py).
  static std::map<std::string, cv::Mat> Inputs(const cv::Mat& frame_rgb, const cv::Mat& prev_rgb,
                                               const std::vector<float>& audio,
                                               int64_t audio_start);
  // Every relevant run of windows in `seq` (frames RGB), in time order.
  std::vector<ModelEvent> Scan(const Sequence& seq, const EventScanOptions& options = {}) const;
  const OnnxModel& model() const { return model_; }

 private:
  OnnxModel model_;
};

// The depth regressor (docs/models.md#depth-regressor): the range from the audio anchored at
// T̂_video + t_hw and (where the model takes it) the object's RGB-F crop at I_e.
struct DepthInput {
  double t_video_s = 0;  // T̂_video (the ms level's)
  double t_hw_s = 0;     // the calibrated device offset used for the event
  int frame_e = -1;      // I_e in `seq`'s frames
  cv::Rect box;          // the object's box at I_e, in `seq`'s pixels
};
struct DepthOutput {
  double range_m = 0;
  double delay_s = 0;  // the delay T the model found
};
class DepthModel {
 public:
  explicit DepthModel(const std::filesystem::path& path);
  bool uses_rgbf() const { return model_.HasInput("rgbf"); }
  // `seq` frames must be RGB (a dataset's; LoadClip gives BGR: convert first).
  DepthOutput Run(const Sequence& seq, const DepthInput& in) const;
  // The tensors Run feeds the network.
  std::map<std::string, cv::Mat> Inputs(const Sequence& seq, const DepthInput& in) const;
  const OnnxModel& model() const { return model_; }

 private:
  OnnxModel model_;
};

}  // namespace avd::pipeline
