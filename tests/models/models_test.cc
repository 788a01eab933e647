// The learned models through OpenCV DNN (pipeline/models.cc) against PyTorch: networks trained
// for a few steps on the fixture datasets by the real training scripts (make_parity.py), their
// ONNX files run in C++ on the inputs the Python loaders built, and those inputs built again in
// C++ from the dataset (the tensor contract of docs/models.md, at both ends).
#include "libavd/pipeline/models.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>

#include "libavd/core/error.h"
#include "libavd/dataset/reader.h"
#include "libavd/eval/runner.h"
#include "support/test_support.h"

namespace avd::pipeline {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

fs::path Dir() {
  const char* d = std::getenv("AVD_FIXTURES");
  return fs::path(d ? d : "") / "models-tiny";
}

json Index() {
  std::ifstream in(Dir() / "parity.json");
  EXPECT_TRUE(in) << "no " << (Dir() / "parity.json") << " (fixture models_tiny)";
  return json::parse(in);
}

cv::Mat Load(const json& t) {
  std::vector<int> dims;
  for (const auto& d : t["shape"]) dims.push_back(d.get<int>());
  cv::Mat m(static_cast<int>(dims.size()), dims.data(), CV_32F);
  std::ifstream in(Dir() / t["file"].get<std::string>(), std::ios::binary);
  in.read(reinterpret_cast<char*>(m.ptr<float>()),
          static_cast<std::streamsize>(m.total() * sizeof(float)));
  EXPECT_TRUE(in) << t["file"];
  return m;
}

double MaxAbs(const cv::Mat& a, const cv::Mat& b) {
  EXPECT_EQ(a.total(), b.total());
  double worst = 0;
  for (size_t i = 0; i < std::min(a.total(), b.total()); ++i)
    worst = std::max(worst, static_cast<double>(std::abs(a.ptr<float>()[i] - b.ptr<float>()[i])));
  return worst;
}

std::vector<std::string> OutputNames(const std::string& model) {
  if (model == "mavnet") return {"mask", "relevance"};
  return {"range_m", "delay_s"};
}

TEST(Models, OpenCvDnnGivesPyTorchsOutputsOnTheSameInputs) {
  const json idx = Index();
  ASSERT_EQ(idx["models"].size(), 3U);
  for (const auto& [name, m] : idx["models"].items()) {
    const fs::path onnx = Dir() / m["onnx"].get<std::string>();
    std::unique_ptr<EventModel> event;
    std::unique_ptr<DepthModel> depth;
    if (name == "mavnet")
      event = std::make_unique<EventModel>(onnx);
    else
      depth = std::make_unique<DepthModel>(onnx);
    const OnnxModel& model = event ? event->model() : depth->model();
    EXPECT_EQ(model.signature().opset, 11);
    EXPECT_EQ(depth && depth->uses_rgbf(), name == "depth") << name;
    ASSERT_FALSE(m["items"].empty());
    for (const json& item : m["items"]) {
      std::map<std::string, cv::Mat> inputs;
      for (const auto& [k, t] : item["inputs"].items()) inputs[k] = Load(t);
      const std::vector<cv::Mat> out = model.Run(inputs);
      const std::vector<std::string> names = OutputNames(name);
      ASSERT_EQ(out.size(), names.size());
      for (size_t k = 0; k < names.size(); ++k) {
        const cv::Mat want = Load(item["outputs"][names[k]]);
        // 1e-4 in each output's unit; range_m (metres, tens of them) to 1e-4 of itself: it is
        // v x the expected delay over 1536 bins, whose float32 sums in two libraries differ by
        // a few 1e-7 s, i.e. ~1e-4 m at 40 m (delay_s itself is held to 1e-4 s)
        const double scale = names[k] == "range_m"
                                 ? std::max(1.0, std::abs(static_cast<double>(want.at<float>(0))))
                                 : 1.0;
        EXPECT_LE(MaxAbs(out[k], want), 1e-4 * scale)
            << name << " " << names[k] << " " << item["sequence"];
      }
    }
  }
}

TEST(Models, CppBuildsTheInputsThePythonLoadersBuild) {
  const json idx = Index();
  const json& mav = idx["models"]["mavnet"];
  for (const json& item : mav["items"]) {
    const dataset::SplitReader rd(mav["dataset"].get<std::string>(), item["split"]);
    const dataset::SequenceData s = rd.Read(item["sequence"], true, false);
    const dataset::SequenceData a = rd.Read(item["audio_sequence"], false, false);
    const auto in = EventModel::Inputs(s.frames_rgb.at(item["frame"].get<size_t>()),
                                       s.frames_rgb.at(item["prev_frame"].get<size_t>()), a.audio,
                                       item["audio_start"].get<int64_t>());
    for (const char* k : {"rgb", "flow", "audio"})
      EXPECT_LE(MaxAbs(in.at(k), Load(item["inputs"][k])), 1e-4) << "mavnet " << k;
  }
  for (const char* name : {"depth", "depth-no-rgbf"}) {
    const json& m = idx["models"][name];
    const DepthModel model(Dir() / m["onnx"].get<std::string>());
    for (const json& item : m["items"]) {
      const dataset::SplitReader rd(m["dataset"].get<std::string>(), item["split"]);
      const dataset::SequenceData s = rd.Read(item["sequence"], true, false);
      const Sequence seq = eval::ToPipelineSequence(s);  // as avd-eval run builds it
      DepthInput d;
      d.t_video_s = item["t_video_s"];
      d.t_hw_s = item["t_hw_s"];
      d.frame_e = item["frame_e"];
      const auto& b = item["box"];
      d.box = cv::Rect(b[0], b[1], b[2], b[3]);
      const auto in = model.Inputs(seq, d);
      EXPECT_EQ(in.size(), item["inputs"].size()) << name;
      for (const auto& [k, t] : item["inputs"].items())
        EXPECT_LE(MaxAbs(in.at(k), Load(t)), 1e-4) << name << " " << k << " " << item["sequence"];
    }
  }
}

TEST(Models, AModelWithOtherInputsIsRefusedSayingWhatWasExpected) {
  try {
    const DepthModel wrong(Dir() / "mavnet.onnx");
    FAIL() << "MAVNet loaded as a depth regressor";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("mavnet.onnx: not a depth regressor model"), std::string::npos) << what;
    EXPECT_NE(what.find("expected inputs audio [1, 1, 12288], speed_of_sound_m_s [1, 1]"),
              std::string::npos)
        << what;
    EXPECT_NE(
        what.find("it has inputs rgb [1, 3, 64, 64], flow [1, 2, 64, 64], audio [1, 1, 3200]"),
        std::string::npos)
        << what;
  }
  EXPECT_THROW(EventModel(Dir() / "depth.onnx"), Error);
}

TEST(Models, AFileThatIsNotOnnxIsRefusedWithTheByteOffset) {
  const fs::path bad = fs::temp_directory_path() / "avd-models-test-bad.onnx";
  {
    std::ofstream out(bad, std::ios::binary);
    out << "\x3a\xff\xff\xff\x0f not a model";  // field 7, length-delimited, length past the end
  }
  try {
    ReadOnnxSignature(bad);
    FAIL() << "read a signature from garbage";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("avd-models-test-bad.onnx: not an ONNX model: a field runs past its "
                        "message at byte 5"),
              std::string::npos)
        << what;
  }
  fs::remove(bad);
}

// avd-eval run with the fixture models: a row per model beside the pipeline's, the depth model's
// ranges for exactly the events of the method it follows (what DepthModel gives for them), the
// event model's own events, the cost of each model, and a model of the wrong kind refused.
TEST(Models, AvdEvalScoresEachModelBesideThePipeline) {
  test::TempDir tmp;
  const fs::path fx = Dir().parent_path();
  const std::string models =
      StrCat(" --event-model ", test::Quote((Dir() / "mavnet.onnx").string()), " --depth-model ",
             test::Quote((Dir() / "depth.onnx").string()), " --depth-model ",
             test::Quote((Dir() / "depth-no-rgbf.onnx").string()));
  const fs::path data = fx / "augment20-delta";
  const auto r = test::RunCommand(StrCat(test::Quote(test::ToolPath("avd-eval").string()),
                                         " -q run --dataset ", test::Quote(data.string()),
                                         " --split train --event-threshold 0.01", models,
                                         " --report ", test::Quote((tmp / "rep").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(tmp / "rep" / "report.json");
  const json rep = json::parse(in);
  std::map<std::string, int> predicted;
  for (const json& g : rep["groups"]) {
    if (g["method"] != "zed") predicted[g["method"]] = g["events"]["predicted"];
  }
  for (const char* m : {"fbdepth", "fbdepth+depth:depth", "fbdepth+depth-no-rgbf:depth-no-rgbf",
                        "mavnet:mavnet", "mavnet:mavnet+depth:depth"})
    EXPECT_TRUE(predicted.count(m)) << m;
  EXPECT_EQ(predicted["fbdepth+depth:depth"], predicted["fbdepth"]);
  EXPECT_EQ(predicted["mavnet:mavnet+depth:depth"], predicted["mavnet:mavnet"]);
  ASSERT_EQ(rep["timing"]["models"].size(), 3U);
  for (const json& m : rep["timing"]["models"]) EXPECT_GT(m["runs"].get<int>(), 0) << m.dump();
  // One depth prediction again by hand: the same range.
  std::ifstream pl(tmp / "rep" / "predictions.jsonl");
  std::string line;
  const DepthModel depth(Dir() / "depth.onnx");
  int checked = 0;
  while (std::getline(pl, line) && checked < 2) {
    const json p = json::parse(line);
    if (p["method"] != "fbdepth+depth:depth") continue;
    const dataset::SplitReader rd(data, "train");
    const dataset::SequenceData s = rd.Read(p["sequence"], true, false);
    const Sequence seq = eval::ToPipelineSequence(s);  // as avd-eval run builds it
    const auto& b = p["bbox"];
    const DepthOutput d = depth.Run(
        seq, {p["t_video_s"], p["t_hw_s"], p["frame_e"], cv::Rect(b[0], b[1], b[2], b[3])});
    EXPECT_NEAR(d.range_m, p["range_m"].get<double>(), 1e-6) << line;
    ++checked;
  }
  EXPECT_EQ(checked, 2);
  const auto wrong = test::RunCommand(StrCat(
      test::Quote(test::ToolPath("avd-eval").string()), " -q run --dataset ",
      test::Quote(data.string()), " --depth-model ", test::Quote((Dir() / "mavnet.onnx").string()),
      " --report ", test::Quote((tmp / "rep2").string())));
  EXPECT_EQ(wrong.exit_code, 1);
  EXPECT_NE(wrong.err.find("not a depth regressor model"), std::string::npos) << wrong.err;
  EXPECT_FALSE(fs::exists(tmp / "rep2"));
}

// The event-model path on real fixture events, with a hand-made network of MAVNet's signature
// (make_parity.py's oracle: relevant where the window's audio is loud, the object where the flow
// moves): runs of windows, a sound per onset in them, the turn of the object nearest the mask.
// Measured on augment20's test split: as many of its scored events found as by the pipeline
// (2 of 3 on the synth's first layout, 1 of 3 since the 2026-12-21 layout), precision 1.
TEST(Models, AHandMadeEventModelFindsTheFixturesEvents) {
  test::TempDir tmp;
  const auto r = test::RunCommand(
      StrCat(test::Quote(test::ToolPath("avd-eval").string()), " -q run --dataset ",
             test::Quote((Dir().parent_path() / "augment20-delta").string()),
             " --split test --event-model ", test::Quote((Dir() / "oracle.onnx").string()),
             " --report ", test::Quote((tmp / "rep").string())));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream in(tmp / "rep" / "report.json");
  const json rep = json::parse(in);
  const json* oracle = nullptr;
  const json* physics = nullptr;
  for (const json& g : rep["groups"]) {
    if (g["method"] == "mavnet:oracle") oracle = &g;
    if (g["method"] == "fbdepth") physics = &g;
  }
  ASSERT_NE(oracle, nullptr);
  ASSERT_NE(physics, nullptr);
  const json& ev = (*oracle)["events"];
  EXPECT_GE(ev["found_scorable"].get<int>(),
            std::max(1, (*physics)["events"]["found_scorable"].get<int>() - 1))
      << ev.dump() << " vs the pipeline's " << (*physics)["events"].dump();
  EXPECT_GE(ev["precision"].get<double>(), 0.8) << ev.dump();
}

}  // namespace
}  // namespace avd::pipeline
