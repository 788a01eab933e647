#include "libavd/eval/runner.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>

#include "libavd/core/error.h"
#include "libavd/core/parallel.h"
#include "libavd/core/progress.h"
#include "libavd/dataset/manifest.h"
#include "libavd/eval/metrics.h"
#include "libavd/pipeline/depth.h"
#include "libavd/pipeline/sequence.h"

namespace avd::eval {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "eval.run";

}  // namespace

void RunOptions::Check() const {
  CheckOption(!dataset.empty(), kComponent, "--dataset is required");
  CheckOption(!fps.empty() && !interps.empty(), kComponent, "at least one fps and one interp");
  for (double f : fps)
    CheckOption(std::isfinite(f) && f > 0 && f <= 1000, kComponent, "fps must lie in (0, 1000]");
  CheckOption(jobs >= 0 && jobs <= 1024, kComponent, "jobs must lie in [0, 1024]");
  pipeline.Check();
}

pipeline::Sequence ToPipelineSequence(const dataset::SequenceData& s) {
  pipeline::Sequence q;
  q.id = s.id;
  q.frames = s.frames_rgb;
  q.pts_s = s.pts_s;
  q.audio = s.audio;
  q.audio_rate = s.audio_rate;
  q.audio_t0_s = s.audio_t0_s;
  q.temperature_c = s.attrs.value("temperature_c", 20.0);
  q.device = dataset::DeviceOf(s.attrs);
  q.material = s.attrs.value("material", "");
  return q;
}

std::vector<Prediction> RunOnSplit(const RunOptions& o, const pipeline::Calibration& cal,
                                   RunTiming* timing) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const dataset::SplitReader rd(o.dataset, o.split);
  const pipeline::Pipeline pipe(o.pipeline);
  // Before any work: the rates asked for must be ones the sequences give (the first stands for
  // all; a sequence of another rate still fails on its own below).
  if (!rd.ids().empty()) {
    const std::vector<double> pts = rd.Pts(rd.ids()[0]);
    for (double fps : o.fps)
      pipeline::CheckSubsampleRate(pts, fps, StrCat("the sequences (", rd.ids()[0], ")"));
  }
  std::vector<std::vector<Prediction>> per(rd.ids().size());
  std::atomic<int> frames{0};
  Progress progress(StrCat("avd-eval: ", o.split), static_cast<int64_t>(rd.ids().size()),
                    o.progress && StderrIsTerminal());
  // A failing sequence (unreadable, a rate it cannot give) fails the run: scores over a subset
  // would not be the split's.
  ParallelFor(
      rd.ids().size(), {.jobs = o.jobs},
      [&](size_t i) {
        const dataset::SequenceData data = rd.Read(rd.ids()[i], /*frames=*/true, /*masks=*/false);
        const pipeline::Sequence full = ToPipelineSequence(data);
        frames += static_cast<int>(full.frames.size());
        for (double fps : o.fps) {
          pipeline::CheckSubsampleRate(full.pts_s, fps,
                                       StrCat("sequence ", data.id, " of ", rd.path().string()));
          const int n = pipeline::SubsampleStep(full.pts_s, fps);
          const pipeline::Sequence seq = n == 1 ? full : full.Subsampled(n);
          const auto results = pipe.RunAll(seq, cal, o.interps);
          for (const auto& [interp, res] : results) {
            for (const pipeline::Event& e : res.events) {
              Prediction p;
              p.sequence = data.id;
              p.range_m = e.range_m;
              p.t_video_s = e.t_video_s;
              p.t_audio_s = e.t_audio_s;
              p.frame_e = e.frame_e * n;  // in the sequence's own frames
              p.frame_s = e.frame_s * n;
              p.bbox = e.bbox;
              p.mask = e.mask;
              p.confidence = e.confidence;
              p.method = "fbdepth";
              p.fps = fps;
              p.interp = pipeline::InterpName(interp);
              p.t_hw_s = e.t_hw_s;
              per[i].push_back(std::move(p));
            }
          }
        }
      },
      [&](size_t) { progress.Advance(); });
  progress.Finish();
  std::vector<Prediction> out;
  for (auto& v : per) {
    for (Prediction& p : v) out.push_back(std::move(p));
  }
  if (timing) {
    timing->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    timing->sequences = static_cast<int>(rd.ids().size());
    timing->frames = frames;
  }
  return out;
}

json CalibrationResult::ToJson() const {
  json j = calibration.ToJson();
  j["events"] = events;
  j["rejected"] = rejected;
  j["spread_s"] = spread_s;
  return j;
}

namespace {
// Where the split has exact truth (a synthetic session), the onset picker's delay per material,
// from the predictions matched to truth events (shrunk towards 0 when a material has few); the
// lidar ranges then give t_hw from the corrected onsets.
std::map<std::string, double> OnsetDelays(const std::vector<Prediction>& preds,
                                          const std::vector<dataset::EventRecord>& truth) {
  std::map<std::string, std::vector<double>> delays;
  for (const Prediction& p : preds) {
    const dataset::EventRecord* best = nullptr;
    double bd = 0.02;
    for (const dataset::EventRecord& e : truth) {
      if (e.truth && e.audible && e.visible && e.sequence == p.sequence &&
          std::abs(e.t_video_s - p.t_video_s) < bd) {
        bd = std::abs(e.t_video_s - p.t_video_s);
        best = &e;
      }
    }
    if (best && std::abs(p.t_audio_s - best->t_audio_s) < 0.005)
      delays[best->material].push_back(p.t_audio_s - best->t_audio_s);
  }
  std::map<std::string, double> out;
  for (const auto& [m, v] : delays) {
    const double n = static_cast<double>(v.size());
    out[m] = Median(v) * n / (n + 2.0);
  }
  return out;
}

struct OffsetSample {
  std::string device, material;
  double offset;
};

// Robust consensus on the offsets: the median, then the pairs within 10 ms of it (a farther one
// is a mismatched sound) and the median again; per device too. Sets t_hw_s, events, rejected and
// spread_s; returns the pairs kept.
std::vector<OffsetSample> Consensus(const std::vector<OffsetSample>& samples,
                                    CalibrationResult* r) {
  std::vector<double> all;
  all.reserve(samples.size());
  for (const OffsetSample& s : samples) all.push_back(s.offset);
  const double first = Median(all);
  std::vector<OffsetSample> kept;
  for (const OffsetSample& s : samples) {
    if (std::abs(s.offset - first) <= 0.010) kept.push_back(s);
  }
  r->rejected = static_cast<int>(samples.size() - kept.size());
  r->events = static_cast<int>(kept.size());
  std::vector<double> ko;
  ko.reserve(kept.size());
  for (const OffsetSample& s : kept) ko.push_back(s.offset);
  r->calibration.calibrated = true;
  r->calibration.t_hw_s = Median(ko);
  std::vector<double> dev;
  dev.reserve(ko.size());
  for (double x : ko) dev.push_back(std::abs(x - r->calibration.t_hw_s));
  r->spread_s = Median(dev);
  std::map<std::string, std::vector<double>> by_device;
  for (const OffsetSample& s : kept) by_device[s.device].push_back(s.offset);
  for (const auto& [d, v] : by_device) {
    if (!d.empty()) r->calibration.device_t_hw_s[d] = Median(v);
  }
  return kept;
}

// The onset of a soft impact is picked later than a hard one's: each material's share of the
// offset, shrunk towards 0 when it has few events.
void MaterialOffsets(const std::vector<OffsetSample>& kept, pipeline::Calibration* cal) {
  std::map<std::string, std::vector<double>> by_mat;
  for (const OffsetSample& s : kept)
    by_mat[s.material].push_back(s.offset - cal->For(s.device, ""));
  for (const auto& [m, v] : by_mat) {
    if (m.empty()) continue;
    const double n = static_cast<double>(v.size());
    cal->material_offset_s[m] = Median(v) * n / (n + 3.0);
  }
}
}  // namespace

CalibrationResult CalibrateOnSplit(const RunOptions& o_in, bool per_material) {
  RunOptions o = o_in;
  o.fps = {o.fps.empty() ? 240.0 : *std::max_element(o.fps.begin(), o.fps.end())};
  o.interps = {pipeline::Interp::kFlow};
  const dataset::SplitReader rd(o.dataset, o.split);
  pipeline::Calibration none;
  std::vector<Prediction> preds = RunOnSplit(o, none);
  CalibrationResult r;
  std::map<std::string, json> attrs;
  for (const std::string& id : rd.ids()) attrs[id] = rd.Attrs(id);
  r.calibration.onset_delay_s = OnsetDelays(preds, rd.Events());
  for (Prediction& p : preds)
    p.t_audio_s -= r.calibration.OnsetDelay(attrs.at(p.sequence).value("material", ""));
  std::vector<OffsetSample> samples;
  for (const Prediction& p : preds) {
    const json& at = attrs.at(p.sequence);
    if (!at["range_m"].is_number()) continue;
    samples.push_back({dataset::DeviceOf(at), at.value("material", ""),
                       pipeline::OffsetFor(p.t_video_s, p.t_audio_s, at["range_m"].get<double>(),
                                           at.value("temperature_c", 20.0))});
  }
  if (samples.empty())
    throw Error(
        "eval.calibrate",
        StrCat(rd.path().string(), ": no event detected in the split: nothing to calibrate on"));
  const std::vector<OffsetSample> kept = Consensus(samples, &r);
  if (per_material) MaterialOffsets(kept, &r.calibration);
  return r;
}

}  // namespace avd::eval
