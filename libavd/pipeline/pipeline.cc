#include "libavd/pipeline/pipeline.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "libavd/core/error.h"
#include "libavd/pipeline/depth.h"

namespace avd::pipeline {
using nlohmann::json;

double Calibration::For(const std::string& device, const std::string& material) const {
  double t = t_hw_s;
  if (auto it = device_t_hw_s.find(device); it != device_t_hw_s.end()) t = it->second;
  if (auto it = material_offset_s.find(material); it != material_offset_s.end()) t += it->second;
  return t;
}

double Calibration::OnsetDelay(const std::string& material) const {
  const auto it = onset_delay_s.find(material);
  return it == onset_delay_s.end() ? 0.0 : it->second;
}

json Calibration::ToJson() const {
  return {{"format", "avd-calibration"},
          {"version", 1},
          {"t_hw_s", t_hw_s},
          {"devices", device_t_hw_s},
          {"material_offsets_s", material_offset_s},
          {"onset_delay_s", onset_delay_s}};
}

Calibration Calibration::FromJson(const json& j) {
  Calibration c;
  c.calibrated = true;
  c.t_hw_s = j.at("t_hw_s").get<double>();
  if (j.contains("devices")) c.device_t_hw_s = j["devices"].get<std::map<std::string, double>>();
  if (j.contains("material_offsets_s"))
    c.material_offset_s = j["material_offsets_s"].get<std::map<std::string, double>>();
  if (j.contains("onset_delay_s"))
    c.onset_delay_s = j["onset_delay_s"].get<std::map<std::string, double>>();
  return c;
}

void PipelineOptions::Check() const {
  CheckOption(min_range_m >= 0 && max_range_m > min_range_m, "pipeline",
              "range window must satisfy 0 <= min < max");
  CheckOption(readout_s >= 0, "pipeline", "readout_s must be >= 0");
}

Pipeline::Pipeline(const PipelineOptions& options) : o_(options) { o_.Check(); }

PipelineResult Pipeline::Run(const Sequence& seq, const Calibration& calibration) const {
  return RunAll(seq, calibration, {o_.interp}).at(o_.interp);
}

std::map<Interp, PipelineResult> Pipeline::RunAll(const Sequence& seq, const Calibration& cal,
                                                  const std::vector<Interp>& interps) const {
  std::map<Interp, PipelineResult> out;
  for (Interp i : interps) out[i] = PipelineResult{};
  if (seq.frames.size() < 6 || seq.audio.empty()) return out;
  // What comes from files (a dataset's attributes, calib.json, a command line) is checked here
  // once: a NaN would flow silently into every time and range.
  if (!(std::isfinite(seq.temperature_c) && seq.temperature_c >= -90 && seq.temperature_c <= 70)) {
    throw Error("pipeline", StrCat(seq.id, ": temperature ", seq.temperature_c,
                                   " C is not an air temperature (-90 to 70)"));
  }
  if (!std::isfinite(seq.audio_t0_s))
    throw Error("pipeline", StrCat(seq.id, ": the audio start time is not a number"));
  for (size_t i = 0; i < seq.pts_s.size(); ++i) {
    if (!std::isfinite(seq.pts_s[i]) || (i > 0 && !(seq.pts_s[i] > seq.pts_s[i - 1]))) {
      throw Error("pipeline", StrCat(seq.id, ": frame ", i, " has PTS ", seq.pts_s[i],
                                     " s, not after the frame before"));
    }
  }
  const Foreground fg(seq.frames, o_.foreground);
  const std::vector<VisualCandidate> visual = VisualEventDetector(o_.visual).Detect(seq, fg);
  const OnsetDetector onset(o_.onset);
  const std::vector<AudioCandidate> audio =
      onset.Candidates(seq.audio, seq.audio_rate, seq.audio_t0_s);
  const FrameLocalizer frame(o_.frame);
  const ContactTimer timer(o_.ms);
  const double v = SpeedOfSound(seq.temperature_c);
  const double t_hw = cal.For(seq.device, seq.material);
  if (!(std::isfinite(t_hw) && std::abs(t_hw) <= 10)) {
    throw Error("pipeline", StrCat("the device offset t_hw ", t_hw, " s for ", seq.device,
                                   " is not a clock offset (at most 10 s)"));
  }
  const double lo_hw = cal.calibrated ? t_hw : o_.uncalibrated_t_hw_min_s;
  const double hi_hw = cal.calibrated ? t_hw : o_.uncalibrated_t_hw_max_s;
  for (auto& [interp, res] : out) {
    res.visual_candidates = static_cast<int>(visual.size());
    res.audio_candidates = static_cast<int>(audio.size());
  }
  // Frame level for every visual turn, then the sounds: each turn's first sound in its window;
  // a sound heard once goes to the strongest turn claiming it, the others look further on.
  struct Turn {
    const VisualCandidate* c;
    FrameLevelResult f;
    double wb, we;
    Onset on;
  };
  std::vector<Turn> turns;
  for (const VisualCandidate& c : visual) {
    FrameLevelResult f = frame.Localize(seq, fg, c);
    if (!f.ok) {
      for (auto& [interp, res] : out)
        res.notes.push_back(StrCat("visual turn at ", c.t_s, " s dropped: ", f.why));
      continue;
    }
    // The sound comes after the light: inside [range_min, range_max] / v (+ t_hw), §IV-A.
    const double margin = 0.003;
    Turn t{&c, std::move(f), 0, 0, {}};
    t.wb = t.f.t_e_s + lo_hw + o_.min_range_m / v - margin;
    t.we = t.f.t_s_s + hi_hw + o_.max_range_m / v + margin;
    turns.push_back(std::move(t));
  }
  std::vector<size_t> order(turns.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return turns[a].c->score > turns[b].c->score; });
  std::vector<double> taken;
  for (size_t i : order) {
    Turn& t = turns[i];
    double from = t.wb;
    for (int attempt = 0; attempt < 4; ++attempt) {
      const Onset on = onset.Detect(seq.audio, seq.audio_rate, seq.audio_t0_s, from, t.we);
      if (on.confidence <= 0) break;
      const bool clash = std::any_of(taken.begin(), taken.end(),
                                     [&](double x) { return std::abs(x - on.t_s) < 0.004; });
      if (!clash) {
        t.on = on;
        taken.push_back(on.t_s);
        break;
      }
      from = on.t_s + 0.004;
    }
    if (t.on.confidence <= 0) {
      for (auto& [interp, res] : out)
        res.notes.push_back(StrCat("visual turn at ", t.f.t_e_s, " s has no sound in its window"));
    }
  }
  // Bounce consistency: turns of one track are one object landing at nearly the same place.
  if (o_.bounce_range_tolerance > 0) {
    std::map<int, std::vector<Turn*>> by_track;
    for (Turn& t : turns) {
      if (t.on.confidence > 0) by_track[t.c->track].push_back(&t);
    }
    const double delay = cal.OnsetDelay(seq.material);
    // Coarse ranges from the middle of each bracket: within half a frame of sound travel.
    auto range_of = [&](const Turn& t, double t_audio) {
      return RangeFromTimes(0.5 * (t.f.t_e_s + t.f.t_s_s), t_audio - delay, t_hw,
                            seq.temperature_c);
    };
    auto tolerance_m = [&](double ref_m, const Turn& t) {
      return o_.bounce_range_tolerance * ref_m + 1.0 + v * (t.f.t_s_s - t.f.t_e_s);
    };
    // The sound `t` should have if its track lies ref_m away: its own pick when that agrees
    // (*as_picked), else one heard near the expected arrival that no other turn took
    // (confidence 0: none).
    auto sound_for = [&](const Turn& t, double ref_m, bool* as_picked) {
      const double tol_m = tolerance_m(ref_m, t);
      *as_picked = std::abs(range_of(t, t.on.t_s) - ref_m) <= tol_m;
      if (*as_picked) return t.on;
      const double tol_s = tol_m / v;
      const double expect = 0.5 * (t.f.t_e_s + t.f.t_s_s) + t_hw + delay + ref_m / v;
      Onset again =
          onset.Detect(seq.audio, seq.audio_rate, seq.audio_t0_s, expect - tol_s, expect + tol_s);
      if (std::any_of(taken.begin(), taken.end(),
                      [&](double x) { return std::abs(x - again.t_s) < 0.004; }))
        again.confidence = 0;
      return again;
    };
    for (auto& [track, ts] : by_track) {
      if (ts.size() < 2) continue;
      // Each turn's sound, taken as right, says where the others' should be. The reference is
      // the turn that explains most of them, as picked or heard again near their expected
      // arrival (a wrong pick among several bounces is outvoted; a knock that drowned one
      // impact explains no other bounce); the strongest sound among equals.
      struct Reading {
        Onset on;
        bool as_picked = false;
      };
      size_t ref = 0;
      int ref_explained = -1;
      std::vector<Reading> ref_readings;
      for (size_t c = 0; c < ts.size(); ++c) {
        const double cand_m = range_of(*ts[c], ts[c]->on.t_s);
        std::vector<Reading> readings(ts.size());
        int explained = 0;
        for (size_t k = 0; k < ts.size(); ++k) {
          if (k == c) continue;
          readings[k].on = sound_for(*ts[k], cand_m, &readings[k].as_picked);
          explained += readings[k].on.confidence > 0;
        }
        if (explained > ref_explained ||
            (explained == ref_explained && ts[c]->on.strength_db > ts[ref]->on.strength_db)) {
          ref = c;
          ref_explained = explained;
          ref_readings = std::move(readings);
        }
      }
      // The chosen reference's readings as they were taken (no second look at the audio).
      const double ref_m = range_of(*ts[ref], ts[ref]->on.t_s);
      for (size_t k = 0; k < ts.size(); ++k) {
        Turn* t = ts[k];
        if (k == ref || ref_readings[k].as_picked) continue;
        Onset on = ref_readings[k].on;
        // Two turns of the track may have heard the same sound again: it goes to the first.
        if (std::any_of(taken.begin(), taken.end(),
                        [&](double x) { return std::abs(x - on.t_s) < 0.004; }))
          on.confidence = 0;
        for (auto& [interp, res] : out) {
          res.notes.push_back(
              StrCat("visual turn at ", t->f.t_e_s, " s: its sound gave ", range_of(*t, t->on.t_s),
                     " m but its track's other bounces ", ref_m, " m; ",
                     on.confidence > 0 ? "took the sound near the expected arrival" : "dropped"));
        }
        t->on = on;
        if (on.confidence > 0) taken.push_back(on.t_s);
      }
    }
  }
  for (Turn& t : turns) {
    if (t.on.confidence <= 0) continue;
    const FrameLevelResult& f = t.f;
    for (auto& [interp, res] : out) {
      const MsLevelResult ms = timer.Time(seq, f, interp);
      Event e;
      e.t_video_s = ms.t_s;
      // A rolling shutter reads the contact's row later than the PTS (mid-frame) says.
      if (o_.readout_s > 0 && !f.mask_e.empty()) {
        const double row = f.box_e.y + f.box_e.height;
        e.t_video_s += o_.readout_s * (row / f.mask_e.rows - 0.5);
      }
      e.t_audio_s = t.on.t_s - cal.OnsetDelay(seq.material);
      e.t_hw_s = t_hw;
      e.range_m = RangeFromTimes(e.t_video_s, e.t_audio_s, t_hw, seq.temperature_c);
      e.frame_e = f.frame_e;
      e.frame_s = f.frame_s;
      e.bbox = f.box_e;
      e.mask = f.mask_e;
      e.confidence = std::clamp(0.5 * t.c->score + 0.5 * t.on.confidence, 0.0, 1.0);
      e.audio_strength_db = t.on.strength_db;
      e.flow_pixels = ms.pixels;
      e.interp = interp;
      res.events.push_back(e);
    }
  }
  for (auto& [interp, res] : out) {
    std::sort(res.events.begin(), res.events.end(),
              [](const Event& a, const Event& b) { return a.t_video_s < b.t_video_s; });
  }
  return out;
}

}  // namespace avd::pipeline
