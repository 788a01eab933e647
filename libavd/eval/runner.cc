#include "libavd/eval/runner.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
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
  CheckOption((shard_count == 0 && shard_index == 0) ||
                  (shard_count > 0 && shard_index >= 1 && shard_index <= shard_count),
              kComponent, "shard K of N needs 1 <= K <= N");
  pipeline.Check();
  scan.Check();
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
  // The phone's intrinsics from the manifest (source pixels) onto the stored crop and scale; a
  // rotated clip's axes differ, so only its focal length is kept.
  if (s.attrs.contains("camera_fx_px") && s.attrs.contains("camera_fy_px")) {
    const double scale = s.attrs.value("scale", 1.0);
    q.focal_px =
        std::sqrt(s.attrs["camera_fx_px"].get<double>() * s.attrs["camera_fy_px"].get<double>()) *
        scale;
    if (s.attrs.value("rotation_deg", 0) == 0) {
      q.principal_px =
          cv::Point2d((s.attrs.value("camera_cx_px", 0.0) - s.attrs.value("crop_x", 0)) * scale,
                      (s.attrs.value("camera_cy_px", 0.0) - s.attrs.value("crop_y", 0)) * scale);
    }
  }
  return q;
}

json ModelTiming::ToJson() const {
  return {{"method", method},
          {"kind", kind},
          {"path", path},
          {"seconds", seconds},
          {"runs", runs},
          {"events", events},
          {"ms_per_run", runs ? 1e3 * seconds / static_cast<double>(runs) : 0.0},
          {"ms_per_event", events ? 1e3 * seconds / static_cast<double>(events) : 0.0}};
}

namespace {
Prediction ToPrediction(const pipeline::Event& e, const std::string& id, int n, double fps,
                        const std::string& method) {
  Prediction p;
  p.sequence = id;
  p.range_m = e.range_m;
  p.t_video_s = e.t_video_s;
  p.t_audio_s = e.t_audio_s;
  p.frame_e = e.frame_e * n;  // in the sequence's own frames
  p.frame_s = e.frame_s * n;
  p.bbox = e.bbox;
  p.mask = e.mask;
  p.confidence = e.confidence;
  p.method = method;
  p.fps = fps;
  p.interp = pipeline::InterpName(e.interp);
  p.t_hw_s = e.t_hw_s;
  p.drift_s = e.drift_s;
  return p;
}

// The models of a run, loaded once (each checked against the contract before any work), with
// their running costs.
struct Models {
  std::vector<std::unique_ptr<pipeline::EventModel>> event;
  std::vector<std::unique_ptr<pipeline::DepthModel>> depth;
  std::vector<std::string> event_method, depth_suffix;
  // per model: seconds (as integer microseconds), runs, events
  std::vector<std::array<std::atomic<int64_t>, 3>> event_cost, depth_cost;

  explicit Models(const RunOptions& o)
      : event_cost(o.event_models.size()), depth_cost(o.depth_models.size()) {
    for (const auto& p : o.event_models) {
      event.push_back(std::make_unique<pipeline::EventModel>(p));
      event_method.push_back("mavnet:" + p.stem().string());
    }
    for (const auto& p : o.depth_models) {
      depth.push_back(std::make_unique<pipeline::DepthModel>(p));
      depth_suffix.push_back(
          StrCat(depth.back()->uses_rgbf() ? "+depth:" : "+depth-no-rgbf:", p.stem().string()));
    }
  }
  std::vector<ModelTiming> Timings(const RunOptions& o) const {
    std::vector<ModelTiming> out;
    auto add = [&](const std::string& method, const char* kind, const std::filesystem::path& p,
                   const std::array<std::atomic<int64_t>, 3>& c) {
      out.push_back({method, kind, p.string(), 1e-6 * static_cast<double>(c[0].load()), c[1].load(),
                     c[2].load()});
    };
    for (size_t k = 0; k < event.size(); ++k)
      add(event_method[k], "event", o.event_models[k], event_cost[k]);
    for (size_t k = 0; k < depth.size(); ++k)
      add(depth_suffix[k].substr(1), "depth", o.depth_models[k], depth_cost[k]);
    return out;
  }
};

int64_t MicrosSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration_cast<std::chrono::microseconds>(std::chrono::steady_clock::now() -
                                                               t0)
      .count();
}

// One sequence at one fps: the physics pipeline's events, each event model's, and every depth
// model's ranges for all of them.
void RunSequence(const RunOptions& o, const pipeline::Pipeline& pipe,
                 const pipeline::Calibration& cal, Models& models, const pipeline::Sequence& seq,
                 const std::string& id, int n, double fps, std::vector<Prediction>* out,
                 std::vector<json>* notes) {
  std::vector<std::pair<std::string, std::map<pipeline::Interp, pipeline::PipelineResult>>> runs;
  runs.emplace_back("fbdepth", pipe.RunAll(seq, cal, o.interps));
  for (size_t k = 0; k < models.event.size(); ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    auto res = pipe.RunAllWithEventModel(seq, cal, o.interps, *models.event[k], o.scan);
    models.event_cost[k][0] += MicrosSince(t0);
    models.event_cost[k][1] +=
        static_cast<int64_t>(seq.frames.size()) /
        std::max(1, static_cast<int>(std::lround(1.0 / (o.scan.low_fps * seq.FrameInterval()))));
    models.event_cost[k][2] += static_cast<int64_t>(res.begin()->second.events.size());
    runs.emplace_back(models.event_method[k], std::move(res));
  }
  for (const auto& [method, results] : runs) {
    for (const auto& [interp, res] : results) {
      notes->push_back({{"sequence", id},
                        {"fps", fps},
                        {"method", method},
                        {"interp", pipeline::InterpName(interp)},
                        {"notes", res.notes}});
      for (const pipeline::Event& e : res.events) {
        out->push_back(ToPrediction(e, id, n, fps, method));
        for (size_t k = 0; k < models.depth.size(); ++k) {
          const auto t0 = std::chrono::steady_clock::now();
          const pipeline::DepthOutput d =
              models.depth[k]->Run(seq, {e.t_video_s, e.t_hw_s, e.frame_e, e.bbox});
          models.depth_cost[k][0] += MicrosSince(t0);
          ++models.depth_cost[k][1];
          ++models.depth_cost[k][2];
          Prediction p = ToPrediction(e, id, n, fps, method + models.depth_suffix[k]);
          p.range_m = d.range_m;
          out->push_back(std::move(p));
        }
      }
    }
  }
}
}  // namespace

std::vector<Prediction> RunOnSplit(const RunOptions& o, const pipeline::Calibration& cal,
                                   RunTiming* timing) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  const dataset::SplitReader rd(o.dataset, o.split);
  const pipeline::Pipeline pipe(o.pipeline);
  Models models(o);
  // Before any work: the rates asked for must be ones the sequences give (the first stands for
  // all; a sequence of another rate still fails on its own below).
  if (!rd.ids().empty()) {
    const std::vector<double> pts = rd.Pts(rd.ids()[0]);
    for (double fps : o.fps)
      pipeline::CheckSubsampleRate(pts, fps, StrCat("the sequences (", rd.ids()[0], ")"));
  }
  std::vector<std::string> ids = rd.ids();
  if (!o.sequences.empty()) {
    for (const std::string& s : o.sequences) {
      if (std::find(ids.begin(), ids.end(), s) == ids.end())
        throw Error(kComponent,
                    StrCat("--sequence ", s, ": no such sequence in the ", o.split, " split of ",
                           o.dataset.string()),
                    ErrorKind::kUsage);
    }
    // In the split's order, each once (an id given twice would be scored twice).
    std::erase_if(ids, [&](const std::string& id) {
      return std::find(o.sequences.begin(), o.sequences.end(), id) == o.sequences.end();
    });
  }
  std::vector<int> places(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) places[i] = static_cast<int>(i);
  if (o.shard_count > 0) {  // every N-th from the K-th, as avd-build and avd-augment shard
    std::vector<std::string> mine;
    std::vector<int> mine_places;
    for (size_t i = static_cast<size_t>(o.shard_index - 1); i < ids.size();
         i += static_cast<size_t>(o.shard_count)) {
      mine.push_back(ids[i]);
      mine_places.push_back(static_cast<int>(i));
    }
    ids = std::move(mine);
    places = std::move(mine_places);
  }
  std::vector<std::vector<Prediction>> per(ids.size());
  std::vector<std::vector<json>> notes(ids.size());
  std::atomic<int> frames{0};
  Progress progress(StrCat("avd-eval: ", o.split), static_cast<int64_t>(ids.size()),
                    o.progress && StderrIsTerminal());
  // A failing sequence (unreadable, a rate it cannot give) fails the run: scores over a subset
  // would not be the split's.
  ParallelFor(
      ids.size(), {.jobs = o.jobs},
      [&](size_t i) {
        const dataset::SequenceData data = rd.Read(ids[i], /*frames=*/true, /*masks=*/false);
        const pipeline::Sequence full = ToPipelineSequence(data);
        frames += static_cast<int>(full.frames.size());
        for (double fps : o.fps) {
          pipeline::CheckSubsampleRate(full.pts_s, fps,
                                       StrCat("sequence ", data.id, " of ", rd.path().string()));
          const int n = pipeline::SubsampleStep(full.pts_s, fps);
          RunSequence(o, pipe, cal, models, n == 1 ? full : full.Subsampled(n), data.id, n, fps,
                      &per[i], &notes[i]);
        }
      },
      [&](size_t) { progress.Advance(); });
  progress.Finish();
  std::vector<Prediction> out;
  for (auto& v : per) {
    for (Prediction& p : v) out.push_back(std::move(p));
  }
  if (timing) {
    for (auto& v : notes) {
      for (json& j : v) timing->notes.push_back(std::move(j));
    }
    timing->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    timing->sequences = static_cast<int>(ids.size());
    timing->sequence_ids = ids;
    timing->sequence_places = places;
    timing->frames = frames;
    timing->models = models.Timings(o);
  }
  return out;
}

json CalibrationResult::ToJson() const {
  json j = calibration.ToJson();
  j["events"] = events;
  j["rejected"] = rejected;
  j["spread_s"] = spread_s;
  if (!drift.is_null()) j["drift"] = drift;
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
  double t_s = 0;  // the contact's video time (the recording's clock)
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

RunOptions CalibrationRun(const RunOptions& o_in) {
  RunOptions o = o_in;
  o.fps = {o.fps.empty() ? 240.0 : *std::max_element(o.fps.begin(), o.fps.end())};
  o.interps = {pipeline::Interp::kFlow};
  return o;
}

CalibrationResult CalibrateOnSplit(const RunOptions& o_in, bool per_material) {
  const RunOptions o = CalibrationRun(o_in);
  return CalibrateFromPredictions(o, RunOnSplit(o, pipeline::Calibration{}), per_material);
}

double TheilSenSlope(const std::vector<double>& t, const std::vector<double>& y) {
  const size_t n = std::min(t.size(), y.size());
  // Every pair up to 200 points; beyond, each point against 100 others spread over the rest.
  const size_t step = n <= 200 ? 1 : std::max<size_t>(1, n / 100);
  std::vector<double> slopes;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; j += n <= 200 ? 1 : step) {
      if (std::abs(t[j] - t[i]) > 1e-9) slopes.push_back((y[j] - y[i]) / (t[j] - t[i]));
    }
  }
  return slopes.empty() ? std::numeric_limits<double>::quiet_NaN() : Median(slopes);
}

namespace {
// The drift fit of one device's offsets (CalibrateOptions::fit_drift).
double FitDeviceDrift(const std::vector<OffsetSample*>& s, double min_span_s, json* fit) {
  std::vector<double> t, y;
  for (const OffsetSample* x : s) {
    t.push_back(x->t_s);
    y.push_back(x->offset);
  }
  return FitDriftLine(t, y, min_span_s, fit);
}
}  // namespace

double FitDriftLine(const std::vector<double>& t, const std::vector<double>& y, double min_span_s,
                    json* fit) {
  const auto [lo, hi] = std::minmax_element(t.begin(), t.end());
  const double span = t.empty() ? 0 : *hi - *lo;
  if (t.size() < 3 || span < min_span_s) {
    *fit = {{"fitted", false},
            {"events", t.size()},
            {"span_s", span},
            {"reason", StrCat("drift needs 3 events or more over at least ", min_span_s,
                              " s of recording: these span ", span, " s")}};
    return std::numeric_limits<double>::quiet_NaN();
  }
  double slope = TheilSenSlope(t, y);
  // Off the line by over 10 ms: a mismatched sound (as Consensus); fitted again without them.
  auto inliers = [&](double b, std::vector<double>* ti, std::vector<double>* yi) {
    std::vector<double> r;
    for (size_t i = 0; i < t.size(); ++i) r.push_back(y[i] - b * t[i]);
    const double mid = Median(r);
    for (size_t i = 0; i < t.size(); ++i) {
      if (std::abs(r[i] - mid) <= 0.010) ti->push_back(t[i]), yi->push_back(y[i]);
    }
  };
  std::vector<double> ti, yi;
  inliers(slope, &ti, &yi);
  slope = TheilSenSlope(ti, yi);
  // The slope's standard error from the inliers' scatter about the line.
  double tm = 0, ss = 0, rr = 0;
  for (double x : ti) tm += x / static_cast<double>(ti.size());
  std::vector<double> res;
  for (size_t i = 0; i < ti.size(); ++i) res.push_back(yi[i] - slope * ti[i]);
  const double icpt = Median(res);
  for (size_t i = 0; i < ti.size(); ++i) {
    ss += (ti[i] - tm) * (ti[i] - tm);
    rr += (res[i] - icpt) * (res[i] - icpt);
  }
  const double se =
      ti.size() > 2 && ss > 0 ? std::sqrt(rr / static_cast<double>(ti.size() - 2) / ss) : 0;
  *fit = {{"fitted", true}, {"events", ti.size()},      {"outliers", t.size() - ti.size()},
          {"span_s", span}, {"drift_ppm", slope * 1e6}, {"stderr_ppm", se * 1e6}};
  return slope;
}

CalibrationResult CalibrateFromPredictions(const RunOptions& o, std::vector<Prediction> preds,
                                           bool per_material) {
  CalibrateOptions c;
  c.per_material = per_material;
  return CalibrateFromPredictions(o, std::move(preds), c);
}

CalibrationResult CalibrateFromPredictions(const RunOptions& o, std::vector<Prediction> preds,
                                           const CalibrateOptions& co) {
  const bool per_material = co.per_material;
  const dataset::SplitReader rd(o.dataset, o.split);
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
                                           at.value("temperature_c", 20.0)),
                       p.t_video_s});
  }
  if (samples.empty())
    throw Error(
        "eval.calibrate",
        StrCat(rd.path().string(), ": no event detected in the split: nothing to calibrate on"));
  if (co.fit_drift) {
    // Per device: its drift, then its offsets detrended to t_ref = 0 for the usual consensus.
    std::map<std::string, std::vector<OffsetSample*>> by_device;
    for (OffsetSample& s : samples) by_device[s.device].push_back(&s);
    r.drift = json::object();
    size_t most = 0;
    for (auto& [device, group] : by_device) {
      json fit;
      const double slope = FitDeviceDrift(group, co.min_drift_span_s, &fit);
      r.drift[device.empty() ? "default" : device] = fit;
      if (!std::isfinite(slope)) continue;
      for (OffsetSample* s : group) s->offset -= slope * s->t_s;
      if (!device.empty()) r.calibration.device_drift_ppm[device] = slope * 1e6;
      if (group.size() > most) {
        most = group.size();
        r.calibration.drift_ppm = slope * 1e6;
      }
    }
    r.calibration.t_ref_s = 0;
  }
  const std::vector<OffsetSample> kept = Consensus(samples, &r);
  if (per_material) MaterialOffsets(kept, &r.calibration);
  return r;
}

}  // namespace avd::eval
