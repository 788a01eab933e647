#include "libavd/pipeline/models.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <mutex>
#include <opencv2/dnn.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libavd/core/error.h"

namespace avd::pipeline {
namespace {
constexpr const char* kComponent = "pipeline.models";

// -- a minimal protobuf wire-format reader, for the few ONNX fields the contract check needs
// (onnx.proto: ModelProto.graph = 7, .opset_import = 8; GraphProto.initializer = 5, .input = 11,
// .output = 12; ValueInfoProto.name = 1, .type = 2; TypeProto.tensor_type = 1; Tensor.shape = 2;
// TensorShapeProto.dim = 1; Dimension.dim_value = 1, .dim_param = 2; TensorProto.name = 8;
// OperatorSetIdProto.domain = 1, .version = 2)
struct Wire {
  const std::string& bytes;
  size_t pos, end;
  const std::string& file;

  [[noreturn]] void Fail(const std::string& why) const {
    throw Error(kComponent, StrCat(file, ": not an ONNX model: ", why, " at byte ", pos));
  }
  bool More() const { return pos < end; }
  uint64_t Varint() {
    uint64_t v = 0;
    for (int shift = 0; shift < 64; shift += 7) {
      if (pos >= end) Fail("a number runs past its message");
      const auto b = static_cast<uint8_t>(bytes[pos++]);
      v |= static_cast<uint64_t>(b & 0x7F) << shift;
      if (!(b & 0x80)) return v;
    }
    Fail("a number longer than 10 bytes");
  }
  // The next field's number and wire type; for a length-delimited one, its payload as a Wire.
  std::pair<uint32_t, uint32_t> Key() {
    const uint64_t k = Varint();
    return {static_cast<uint32_t>(k >> 3), static_cast<uint32_t>(k & 7)};
  }
  Wire Sub() {
    const uint64_t n = Varint();
    if (n > end - pos) Fail("a field runs past its message");
    Wire w{bytes, pos, pos + n, file};
    pos += n;
    return w;
  }
  std::string Text() {
    const Wire w = Sub();
    return bytes.substr(w.pos, w.end - w.pos);
  }
  void Skip(uint32_t type) {
    switch (type) {
      case 0:
        Varint();
        return;
      case 1:
        Advance(8);
        return;
      case 2:
        Sub();
        return;
      case 5:
        Advance(4);
        return;
      default:
        Fail(StrCat("wire type ", type));
    }
  }
  void Advance(size_t n) {
    if (n > end - pos) Fail("a field runs past its message");
    pos += n;
  }
};

std::vector<int64_t> ReadShape(Wire type) {
  std::vector<int64_t> shape;
  while (type.More()) {
    auto [f, t] = type.Key();
    if (f != 1 || t != 2) {
      type.Skip(t);
      continue;
    }
    Wire tensor = type.Sub();
    while (tensor.More()) {
      auto [tf, tt] = tensor.Key();
      if (tf != 2 || tt != 2) {
        tensor.Skip(tt);
        continue;
      }
      Wire dims = tensor.Sub();
      while (dims.More()) {
        auto [df, dt] = dims.Key();
        if (df != 1 || dt != 2) {
          dims.Skip(dt);
          continue;
        }
        Wire dim = dims.Sub();
        int64_t value = -1;
        while (dim.More()) {
          auto [vf, vt] = dim.Key();
          if (vf == 1 && vt == 0)
            value = static_cast<int64_t>(dim.Varint());
          else
            dim.Skip(vt);
        }
        shape.push_back(value);
      }
    }
  }
  return shape;
}

TensorSpec ReadValueInfo(Wire w) {
  TensorSpec s;
  while (w.More()) {
    auto [f, t] = w.Key();
    if (f == 1 && t == 2)
      s.name = w.Text();
    else if (f == 2 && t == 2)
      s.shape = ReadShape(w.Sub());
    else
      w.Skip(t);
  }
  return s;
}

std::string TensorName(Wire w) {
  while (w.More()) {
    auto [f, t] = w.Key();
    if (f == 8 && t == 2) return w.Text();
    w.Skip(t);
  }
  return "";
}

int64_t OpsetVersion(Wire w) {
  std::string domain;
  int64_t version = 0;
  while (w.More()) {
    auto [f, t] = w.Key();
    if (f == 1 && t == 2)
      domain = w.Text();
    else if (f == 2 && t == 0)
      version = static_cast<int64_t>(w.Varint());
    else
      w.Skip(t);
  }
  return domain.empty() || domain == "ai.onnx" ? version : 0;
}

void ReadGraph(Wire g, OnnxSignature* sig) {
  std::vector<TensorSpec> inputs;
  std::vector<std::string> initializers;
  while (g.More()) {
    auto [f, t] = g.Key();
    if (f == 5 && t == 2)
      initializers.push_back(TensorName(g.Sub()));
    else if (f == 11 && t == 2)
      inputs.push_back(ReadValueInfo(g.Sub()));
    else if (f == 12 && t == 2)
      sig->outputs.push_back(ReadValueInfo(g.Sub()));
    else
      g.Skip(t);
  }
  for (TensorSpec& s : inputs) {
    if (std::find(initializers.begin(), initializers.end(), s.name) == initializers.end())
      sig->inputs.push_back(std::move(s));
  }
}

const TensorSpec* Find(const std::vector<TensorSpec>& v, const std::string& name) {
  for (const TensorSpec& s : v) {
    if (s.name == name) return &s;
  }
  return nullptr;
}

std::string SpecsText(const std::vector<TensorSpec>& v) {
  std::string out;
  for (const TensorSpec& s : v)
    out += StrCat(out.empty() ? "" : ", ", s.name, " ", ShapeText(s.shape));
  return out.empty() ? "none" : out;
}
}  // namespace

std::string ShapeText(const std::vector<int64_t>& shape) {
  std::string out = "[";
  for (size_t i = 0; i < shape.size(); ++i)
    out += StrCat(i ? ", " : "", shape[i] < 0 ? std::string("?") : std::to_string(shape[i]));
  return out + "]";
}

OnnxSignature ReadOnnxSignature(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(kComponent, StrCat(path.string(), ": cannot open the model"));
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Wire m{bytes, 0, bytes.size(), path.string()};
  OnnxSignature sig;
  bool graph = false;
  while (m.More()) {
    auto [f, t] = m.Key();
    if (f == 7 && t == 2) {
      ReadGraph(m.Sub(), &sig);
      graph = true;
    } else if (f == 8 && t == 2) {
      sig.opset = std::max(sig.opset, OpsetVersion(m.Sub()));
    } else {
      m.Skip(t);
    }
  }
  if (!graph) m.Fail("no graph");
  return sig;
}

// -- OnnxModel
struct OnnxModel::Pool {
  std::mutex mu;
  std::vector<std::unique_ptr<cv::dnn::Net>> free;
};

OnnxModel::OnnxModel(const std::filesystem::path& path, const std::string& what,
                     const std::vector<TensorSpec>& required,
                     const std::vector<TensorSpec>& optional,
                     const std::vector<TensorSpec>& outputs)
    : path_(path), name_(path.stem().string()), pool_(std::make_unique<Pool>()) {
  sig_ = ReadOnnxSignature(path);
  std::vector<TensorSpec> known = required;
  known.insert(known.end(), optional.begin(), optional.end());
  const std::string expected =
      StrCat("expected inputs ", SpecsText(required),
             optional.empty() ? "" : StrCat(" (optional: ", SpecsText(optional), ")"),
             " and outputs ", SpecsText(outputs), "; it has inputs ", SpecsText(sig_.inputs),
             " and outputs ", SpecsText(sig_.outputs));
  auto refuse = [&](const std::string& why) {
    throw Error(kComponent, StrCat(path.string(), ": not a ", what,
                                   " model (docs/models.md): ", why, ": ", expected));
  };
  for (const TensorSpec& r : required) {
    if (!Find(sig_.inputs, r.name)) refuse(StrCat("no input ", r.name));
  }
  for (const TensorSpec& s : sig_.inputs) {
    const TensorSpec* k = Find(known, s.name);
    if (!k) refuse(StrCat("an input ", s.name, " the contract does not have"));
    if (k->shape != s.shape)
      refuse(StrCat("input ", s.name, " is ", ShapeText(s.shape), ", not ", ShapeText(k->shape)));
  }
  for (const TensorSpec& o : outputs) {
    const TensorSpec* s = Find(sig_.outputs, o.name);
    if (!s) refuse(StrCat("no output ", o.name));
    if (s->shape != o.shape)
      refuse(StrCat("output ", o.name, " is ", ShapeText(s->shape), ", not ", ShapeText(o.shape)));
    output_names_.push_back(o.name);
  }
  // Load once now, so that an importer failure is reported here and not from a worker.
  auto net = std::make_unique<cv::dnn::Net>();
  try {
    *net = cv::dnn::readNetFromONNX(path.string());
  } catch (const cv::Exception& e) {
    throw Error(kComponent, StrCat(path.string(), ": OpenCV DNN cannot load it: ", e.what()));
  }
  net->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
  net->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  pool_->free.push_back(std::move(net));
}

OnnxModel::~OnnxModel() = default;

bool OnnxModel::HasInput(const std::string& name) const {
  return Find(sig_.inputs, name) != nullptr;
}

std::vector<cv::Mat> OnnxModel::Run(const std::map<std::string, cv::Mat>& inputs) const {
  std::unique_ptr<cv::dnn::Net> net;
  {
    const std::lock_guard<std::mutex> lock(pool_->mu);
    if (!pool_->free.empty()) {
      net = std::move(pool_->free.back());
      pool_->free.pop_back();
    }
  }
  if (!net) {
    net = std::make_unique<cv::dnn::Net>(cv::dnn::readNetFromONNX(path_.string()));
    net->setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
    net->setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
  }
  std::vector<cv::Mat> outs;
  try {
    for (const TensorSpec& s : sig_.inputs) {
      const auto it = inputs.find(s.name);
      if (it == inputs.end())
        throw Error(kComponent, StrCat(path_.string(), ": no tensor given for input ", s.name));
      net->setInput(it->second, s.name);
    }
    net->forward(outs, output_names_);
  } catch (const cv::Exception& e) {
    throw Error(kComponent, StrCat(path_.string(), ": OpenCV DNN failed to run it: ", e.what()));
  }
  const std::lock_guard<std::mutex> lock(pool_->mu);
  pool_->free.push_back(std::move(net));
  return outs;
}

// -- inputs
cv::Mat CompressedAudio(const std::vector<float>& audio, int64_t start, int n) {
  const int dims[] = {1, 1, n};
  cv::Mat out(3, dims, CV_32F, cv::Scalar(0));
  auto* o = out.ptr<float>();
  const auto ref = static_cast<float>(contract::kAudioRef);
  const auto norm = static_cast<float>(std::log1p(1.0 / contract::kAudioRef));
  for (int i = 0; i < n; ++i) {
    const int64_t k = start + i;
    if (k < 0 || k >= static_cast<int64_t>(audio.size())) continue;
    const float x = audio[static_cast<size_t>(k)];
    const float c = std::log1p(std::abs(x) / ref) / norm;
    o[i] = x > 0 ? c : (x < 0 ? -c : 0.0F);
  }
  return out;
}

int FlowGapFrames(double frame_interval_s) {
  if (!(frame_interval_s > 0)) return 1;
  return std::max(1, static_cast<int>(std::floor(contract::kFlowGapS / frame_interval_s + 0.5)));
}

cv::Mat RgbBlob(const cv::Mat& rgb) {
  const int dims[] = {1, 3, rgb.rows, rgb.cols};
  cv::Mat out(4, dims, CV_32F);
  std::vector<cv::Mat> planes;
  planes.reserve(3);
  for (int c = 0; c < 3; ++c) planes.emplace_back(rgb.rows, rgb.cols, CV_32F, out.ptr<float>(0, c));
  cv::Mat f;
  rgb.convertTo(f, CV_32F, 1.0 / 255.0);
  cv::split(f, planes);
  return out;
}

cv::Mat FlowBlob(const cv::Mat& prev_rgb, const cv::Mat& rgb) {
  cv::Mat a, b, flow;
  cv::cvtColor(prev_rgb, a, cv::COLOR_RGB2GRAY);
  cv::cvtColor(rgb, b, cv::COLOR_RGB2GRAY);
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(contract::kDisPreset);
  dis->calc(a, b, flow);
  const int dims[] = {1, 2, rgb.rows, rgb.cols};
  cv::Mat out(4, dims, CV_32F);
  std::vector<cv::Mat> planes;
  planes.reserve(2);
  for (int c = 0; c < 2; ++c) planes.emplace_back(rgb.rows, rgb.cols, CV_32F, out.ptr<float>(0, c));
  cv::split(flow, planes);
  for (cv::Mat& p : planes) p /= contract::kFlowScalePx;
  return out;
}

namespace {
cv::Mat Resized(const cv::Mat& img, int size) {
  cv::Mat out;
  cv::resize(img, out, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  return out;
}

// img[y:y+side, x:x+side] with zeros outside the frame (contract.cut).
cv::Mat Cut(const cv::Mat& img, int x, int y, int side) {
  cv::Mat out(side, side, img.type(), cv::Scalar::all(0));
  const cv::Rect in = cv::Rect(x, y, side, side) & cv::Rect(0, 0, img.cols, img.rows);
  if (in.area() > 0) img(in).copyTo(out(cv::Rect(in.x - x, in.y - y, in.width, in.height)));
  return out;
}

cv::Mat Scalar11(double v) {
  cv::Mat m(1, 1, CV_32F);
  m.at<float>(0, 0) = static_cast<float>(v);
  return m;
}
}  // namespace

// -- MAVNet
EventModel::EventModel(const std::filesystem::path& path)
    : model_(
          path, "MAVNet",
          {{"rgb", {1, 3, contract::kMavnetSize, contract::kMavnetSize}},
           {"flow", {1, 2, contract::kMavnetSize, contract::kMavnetSize}},
           {"audio", {1, 1, contract::kMavnetAudioSamples}}},
          {},
          {{"mask", {1, 1, contract::kMavnetSize, contract::kMavnetSize}}, {"relevance", {1, 1}}}) {
}

std::map<std::string, cv::Mat> EventModel::Inputs(const cv::Mat& frame_rgb, const cv::Mat& prev_rgb,
                                                  const std::vector<float>& audio,
                                                  int64_t audio_start) {
  const cv::Mat cur = Resized(frame_rgb, contract::kMavnetSize);
  const cv::Mat prev = Resized(prev_rgb, contract::kMavnetSize);
  return {{"rgb", RgbBlob(cur)},
          {"flow", FlowBlob(prev, cur)},
          {"audio", CompressedAudio(audio, audio_start, contract::kMavnetAudioSamples)}};
}

MavnetOutput EventModel::Run(const cv::Mat& frame_rgb, const cv::Mat& prev_rgb,
                             const std::vector<float>& audio, int64_t audio_start) const {
  const std::vector<cv::Mat> out = model_.Run(Inputs(frame_rgb, prev_rgb, audio, audio_start));
  MavnetOutput r;
  r.mask = cv::Mat(contract::kMavnetSize, contract::kMavnetSize, CV_32F,
                   const_cast<float*>(out[0].ptr<float>()))
               .clone();
  r.relevance = out[1].ptr<float>()[0];
  return r;
}

void EventScanOptions::Check() const {
  CheckOption(std::isfinite(low_fps) && low_fps > 0, kComponent, "low_fps must be > 0");
  CheckOption(threshold > 0 && threshold < 1, kComponent, "threshold must lie in (0, 1)");
  CheckOption(max_gap_windows >= 0, kComponent, "max_gap_windows must be >= 0");
}

bool ModelObject(const ModelWindow& w, cv::Size frame_size, cv::Mat* mask, cv::Point2d* centroid,
                 cv::Rect* box) {
  cv::Mat up, labels, stats, centroids;
  cv::resize(w.mask, up, frame_size, 0, 0, cv::INTER_LINEAR);
  const cv::Mat bin = up > 0.5;
  const int n = cv::connectedComponentsWithStats(bin, labels, stats, centroids, 8, CV_32S);
  int best = 0;
  for (int k = 1; k < n; ++k) {
    if (best == 0 || stats.at<int>(k, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA))
      best = k;
  }
  if (best == 0) return false;
  if (mask) *mask = labels == best;
  *box = cv::Rect(stats.at<int>(best, cv::CC_STAT_LEFT), stats.at<int>(best, cv::CC_STAT_TOP),
                  stats.at<int>(best, cv::CC_STAT_WIDTH), stats.at<int>(best, cv::CC_STAT_HEIGHT));
  *centroid = {centroids.at<double>(best, 0), centroids.at<double>(best, 1)};
  return true;
}

const ModelWindow* ModelEvent::WindowAt(double t_s, double window_s) const {
  const ModelWindow* best = nullptr;
  for (const ModelWindow& w : windows) {
    if (t_s >= w.t_s && t_s < w.t_s + window_s && (!best || w.relevance > best->relevance))
      best = &w;
  }
  return best;
}

namespace {
// A run of relevant windows -> one event.
void CloseRun(double window_s, std::vector<ModelWindow>* run, std::vector<ModelEvent>* out) {
  if (run->empty()) return;
  ModelEvent e;
  e.begin_s = run->front().t_s;
  e.end_s = run->back().t_s + window_s;
  for (const ModelWindow& w : *run) e.relevance = std::max(e.relevance, w.relevance);
  e.windows = std::move(*run);
  out->push_back(std::move(e));
  run->clear();
}
}  // namespace

std::vector<ModelEvent> EventModel::Scan(const Sequence& seq, const EventScanOptions& o) const {
  o.Check();
  std::vector<ModelEvent> out;
  const int n = static_cast<int>(seq.frames.size());
  if (n < 2 || seq.audio.empty()) return out;
  const double dt = seq.FrameInterval();
  const int step = std::max(1, static_cast<int>(std::lround(1.0 / (o.low_fps * dt))));
  const int gap = FlowGapFrames(dt);
  const double window_s = static_cast<double>(contract::kMavnetAudioSamples) / seq.audio_rate;
  std::vector<ModelWindow> run;
  int last_relevant = -1000;
  for (int i = gap, k = 0; i < n; i += step, ++k) {
    // The window starts at the frame's time on the audio clock, the frame being the last shown
    // at its first sample (as avd-augment pairs cuts them).
    const double t = seq.pts_s[static_cast<size_t>(i)];
    const auto start = static_cast<int64_t>(std::ceil((t - seq.audio_t0_s) * seq.audio_rate));
    if (start + contract::kMavnetAudioSamples > static_cast<int64_t>(seq.audio.size())) break;
    MavnetOutput r = Run(seq.frames[static_cast<size_t>(i)],
                         seq.frames[static_cast<size_t>(i - gap)], seq.audio, start);
    const bool relevant = r.relevance >= o.threshold;
    // more than max_gap_windows windows under the threshold end a run
    if (k - last_relevant > o.max_gap_windows + (relevant ? 1 : 0)) CloseRun(window_s, &run, &out);
    if (!relevant) continue;
    last_relevant = k;
    run.push_back({t, i, r.relevance, std::move(r.mask)});
  }
  CloseRun(window_s, &run, &out);
  return out;
}

// -- the depth regressor
DepthModel::DepthModel(const std::filesystem::path& path)
    : model_(path, "depth regressor",
             {{"audio", {1, 1, contract::kDepthAudioSamples}}, {"speed_of_sound_m_s", {1, 1}}},
             {{"rgbf", {1, 5, contract::kDepthSize, contract::kDepthSize}}},
             {{"range_m", {1, 1}}, {"delay_s", {1, 1}}}) {}

std::map<std::string, cv::Mat> DepthModel::Inputs(const Sequence& seq, const DepthInput& in) const {
  const int64_t start = static_cast<int64_t>(std::floor(
                            (in.t_video_s + in.t_hw_s - seq.audio_t0_s) * seq.audio_rate + 0.5)) -
                        contract::kDepthPreSamples;
  std::map<std::string, cv::Mat> inputs = {
      {"audio", CompressedAudio(seq.audio, start, contract::kDepthAudioSamples)},
      {"speed_of_sound_m_s", Scalar11(331.3 * std::sqrt(1.0 + seq.temperature_c / 273.15))}};
  if (uses_rgbf()) {
    if (in.frame_e < 0 || in.frame_e >= static_cast<int>(seq.frames.size()))
      throw Error(kComponent, StrCat(seq.id, ": I_e ", in.frame_e, " is not a frame"));
    const int gap = FlowGapFrames(seq.FrameInterval());
    const cv::Mat& cur = seq.frames[static_cast<size_t>(in.frame_e)];
    const cv::Mat& prev = seq.frames[static_cast<size_t>(std::max(0, in.frame_e - gap))];
    const int side = std::max(contract::kDepthCropMinPx,
                              static_cast<int>(std::ceil(contract::kDepthCropGrow *
                                                         std::max(in.box.width, in.box.height))));
    const double cx = in.box.x + in.box.width / 2.0;
    const double cy = in.box.y + in.box.height / 2.0;
    const int x = static_cast<int>(std::floor(cx - side / 2.0));
    const int y = static_cast<int>(std::floor(cy - side / 2.0));
    const cv::Mat c = Resized(Cut(cur, x, y, side), contract::kDepthSize);
    const cv::Mat p = Resized(Cut(prev, x, y, side), contract::kDepthSize);
    const cv::Mat rgb = RgbBlob(c), flow = FlowBlob(p, c);
    const int dims[] = {1, 5, contract::kDepthSize, contract::kDepthSize};
    cv::Mat rgbf(4, dims, CV_32F);
    const size_t plane = static_cast<size_t>(contract::kDepthSize) * contract::kDepthSize;
    std::copy_n(rgb.ptr<float>(), 3 * plane, rgbf.ptr<float>());
    std::copy_n(flow.ptr<float>(), 2 * plane, rgbf.ptr<float>() + 3 * plane);
    inputs["rgbf"] = rgbf;
  }
  return inputs;
}

DepthOutput DepthModel::Run(const Sequence& seq, const DepthInput& in) const {
  const std::vector<cv::Mat> out = model_.Run(Inputs(seq, in));
  return {out[0].ptr<float>()[0], out[1].ptr<float>()[0]};
}

}  // namespace avd::pipeline
