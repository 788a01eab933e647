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

namespace {
// Two onsets closer than this are one sound (a turn's pick, a bounce heard again, a sound two
// turns claim): the detector's spread on one impact is well under a millisecond, while distinct
// impacts of one throw (its bounces) come tens of milliseconds apart.
constexpr double kSameSoundS = 0.004;
// Slack on each side of a turn's sound window [t_e + range_min / v, t_s + range_max / v]
// (+ t_hw, §IV-A), for the onset's own jitter at the window's edges.
constexpr double kWindowMarginS = 0.003;
// Picks per turn before it gives up: each later pick starts after a sound another turn took.
constexpr int kSoundAttempts = 4;

// What comes from files (a dataset's attributes, calib.json, a command line) is checked once
// here: a NaN would flow silently into every time and range.
void CheckInputs(const Sequence& seq) {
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
}

// A visual turn localised at frame level, its sound window and the sound it was given.
struct Turn {
  const VisualCandidate* c;
  FrameLevelResult f;
  double wb, we;
  Onset on;
};

// What the stages of one sequence share.
struct SequenceRun {
  const Sequence& seq;
  const PipelineOptions& o;
  const Calibration& cal;
  const OnsetDetector& onset;
  double v = 0, t_hw = 0;
  std::vector<double> taken;  // onset times given to a turn
  std::map<Interp, PipelineResult>* out;

  bool Taken(double t) const {
    return std::any_of(taken.begin(), taken.end(),
                       [&](double x) { return std::abs(x - t) < kSameSoundS; });
  }
  void Note(const std::string& note) const {
    for (auto& [interp, res] : *out) res.notes.push_back(note);
  }
  Onset Listen(double from_s, double to_s) const {
    return onset.Detect(seq.audio, seq.audio_rate, seq.audio_t0_s, from_s, to_s);
  }
};

// Frame level for every visual turn, with the window its sound must arrive in.
std::vector<Turn> LocalizeTurns(const SequenceRun& run, const std::vector<VisualCandidate>& visual,
                                const Foreground& fg) {
  const FrameLocalizer frame(run.o.frame);
  const double lo_hw = run.cal.calibrated ? run.t_hw : run.o.uncalibrated_t_hw_min_s;
  const double hi_hw = run.cal.calibrated ? run.t_hw : run.o.uncalibrated_t_hw_max_s;
  std::vector<Turn> turns;
  for (const VisualCandidate& c : visual) {
    FrameLevelResult f = frame.Localize(run.seq, fg, c);
    if (!f.ok) {
      run.Note(StrCat("visual turn at ", c.t_s, " s dropped: ", f.why));
      continue;
    }
    Turn t{&c, std::move(f), 0, 0, {}};
    t.wb = t.f.t_e_s + lo_hw + run.o.min_range_m / run.v - kWindowMarginS;
    t.we = t.f.t_s_s + hi_hw + run.o.max_range_m / run.v + kWindowMarginS;
    turns.push_back(std::move(t));
  }
  return turns;
}

// Each turn, strongest first, takes the first sound in its window that no other turn took.
void AssignSounds(SequenceRun& run, std::vector<Turn>& turns) {
  std::vector<size_t> order(turns.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return turns[a].c->score > turns[b].c->score; });
  for (size_t i : order) {
    Turn& t = turns[i];
    double from = t.wb;
    for (int attempt = 0; attempt < kSoundAttempts; ++attempt) {
      const Onset on = run.Listen(from, t.we);
      if (on.confidence <= 0) break;
      if (!run.Taken(on.t_s)) {
        t.on = on;
        run.taken.push_back(on.t_s);
        break;
      }
      from = on.t_s + kSameSoundS;
    }
    if (t.on.confidence <= 0)
      run.Note(StrCat("visual turn at ", t.f.t_e_s, " s has no sound in its window"));
  }
}

// Bounce consistency for one track's turns (one object landing at nearly one place): the range
// that explains most of them stands; a turn whose sound disagrees gets the sound near its
// expected arrival, or is dropped.
class BounceCheck {
 public:
  explicit BounceCheck(SequenceRun& run)
      : run_(run), delay_(run.cal.OnsetDelay(run.seq.material)) {}

  void Reconcile(const std::vector<Turn*>& ts) {
    // Each turn's sound, taken as right, says where the others' should be. The reference is the
    // turn that explains most of them, as picked or heard again near their expected arrival (a
    // wrong pick among several bounces is outvoted; a knock that drowned one impact explains no
    // other bounce); the strongest sound among equals.
    size_t ref = 0;
    int ref_explained = -1;
    std::vector<Reading> ref_readings;
    for (size_t c = 0; c < ts.size(); ++c) {
      const double cand_m = RangeOf(*ts[c], ts[c]->on.t_s);
      std::vector<Reading> readings(ts.size());
      int explained = 0;
      for (size_t k = 0; k < ts.size(); ++k) {
        if (k == c) continue;
        readings[k].on = SoundFor(*ts[k], cand_m, &readings[k].as_picked);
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
    const double ref_m = RangeOf(*ts[ref], ts[ref]->on.t_s);
    for (size_t k = 0; k < ts.size(); ++k) {
      Turn* t = ts[k];
      if (k == ref || ref_readings[k].as_picked) continue;
      Onset on = ref_readings[k].on;
      // Two turns of the track may have heard the same sound again: it goes to the first.
      if (run_.Taken(on.t_s)) on.confidence = 0;
      run_.Note(StrCat("visual turn at ", t->f.t_e_s, " s: its sound gave ", RangeOf(*t, t->on.t_s),
                       " m but its track's other bounces ", ref_m, " m; ",
                       on.confidence > 0 ? "took the sound near the expected arrival" : "dropped"));
      t->on = on;
      if (on.confidence > 0) run_.taken.push_back(on.t_s);
    }
  }

 private:
  struct Reading {
    Onset on;
    bool as_picked = false;
  };
  // Coarse ranges from the middle of each bracket: within half a frame of sound travel.
  double RangeOf(const Turn& t, double t_audio) const {
    return RangeFromTimes(0.5 * (t.f.t_e_s + t.f.t_s_s), t_audio - delay_, run_.t_hw,
                          run_.seq.temperature_c);
  }
  double ToleranceM(double ref_m, const Turn& t) const {
    return run_.o.bounce_range_tolerance * ref_m + 1.0 + run_.v * (t.f.t_s_s - t.f.t_e_s);
  }
  // The sound `t` should have if its track lies ref_m away: its own pick when that agrees
  // (*as_picked), else one heard near the expected arrival that no other turn took
  // (confidence 0: none).
  Onset SoundFor(const Turn& t, double ref_m, bool* as_picked) const {
    const double tol_m = ToleranceM(ref_m, t);
    *as_picked = std::abs(RangeOf(t, t.on.t_s) - ref_m) <= tol_m;
    if (*as_picked) return t.on;
    const double tol_s = tol_m / run_.v;
    const double expect = 0.5 * (t.f.t_e_s + t.f.t_s_s) + run_.t_hw + delay_ + ref_m / run_.v;
    Onset again = run_.Listen(expect - tol_s, expect + tol_s);
    if (run_.Taken(again.t_s)) again.confidence = 0;
    return again;
  }

  SequenceRun& run_;
  double delay_;
};

void ReconcileBounces(SequenceRun& run, std::vector<Turn>& turns) {
  std::map<int, std::vector<Turn*>> by_track;
  for (Turn& t : turns) {
    if (t.on.confidence > 0) by_track[t.c->track].push_back(&t);
  }
  BounceCheck check(run);
  for (auto& [track, ts] : by_track) {
    if (ts.size() >= 2) check.Reconcile(ts);
  }
}

// The ms level for every requested interpolation, and the events, by contact time.
void Emit(const SequenceRun& run, const std::vector<Turn>& turns) {
  const ContactTimer timer(run.o.ms);
  for (const Turn& t : turns) {
    if (t.on.confidence <= 0) continue;
    const FrameLevelResult& f = t.f;
    for (auto& [interp, res] : *run.out) {
      const MsLevelResult ms = timer.Time(run.seq, f, interp);
      Event e;
      e.t_video_s = ms.t_s;
      // A rolling shutter reads the contact's row later than the PTS (mid-frame) says.
      if (run.o.readout_s > 0 && !f.mask_e.empty()) {
        const double row = f.box_e.y + f.box_e.height;
        e.t_video_s += run.o.readout_s * (row / f.mask_e.rows - 0.5);
      }
      e.t_audio_s = t.on.t_s - run.cal.OnsetDelay(run.seq.material);
      e.t_hw_s = run.t_hw;
      e.range_m = RangeFromTimes(e.t_video_s, e.t_audio_s, run.t_hw, run.seq.temperature_c);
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
  for (auto& [interp, res] : *run.out) {
    std::sort(res.events.begin(), res.events.end(),
              [](const Event& a, const Event& b) { return a.t_video_s < b.t_video_s; });
  }
}
}  // namespace

// Paper §IV: visual turns (event level) → frame level → each turn's sound → bounce
// consistency → ms level and range.
std::map<Interp, PipelineResult> Pipeline::RunAll(const Sequence& seq, const Calibration& cal,
                                                  const std::vector<Interp>& interps) const {
  std::map<Interp, PipelineResult> out;
  for (Interp i : interps) out[i] = PipelineResult{};
  if (seq.frames.size() < 6 || seq.audio.empty()) return out;
  CheckInputs(seq);
  const Foreground fg(seq.frames, o_.foreground);
  const std::vector<VisualCandidate> visual = VisualEventDetector(o_.visual).Detect(seq, fg);
  const OnsetDetector onset(o_.onset);
  const std::vector<AudioCandidate> audio =
      onset.Candidates(seq.audio, seq.audio_rate, seq.audio_t0_s);
  SequenceRun run{
      seq, o_,  cal, onset, SpeedOfSound(seq.temperature_c), cal.For(seq.device, seq.material),
      {},  &out};
  if (!(std::isfinite(run.t_hw) && std::abs(run.t_hw) <= 10)) {
    throw Error("pipeline", StrCat("the device offset t_hw ", run.t_hw, " s for ", seq.device,
                                   " is not a clock offset (at most 10 s)"));
  }
  for (auto& [interp, res] : out) {
    res.visual_candidates = static_cast<int>(visual.size());
    res.audio_candidates = static_cast<int>(audio.size());
  }
  std::vector<Turn> turns = LocalizeTurns(run, visual, fg);
  AssignSounds(run, turns);
  if (o_.bounce_range_tolerance > 0) ReconcileBounces(run, turns);
  Emit(run, turns);
  return out;
}

}  // namespace avd::pipeline
