#include "libavd/pipeline/pipeline.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "libavd/core/assignment.h"
#include "libavd/core/error.h"
#include "libavd/core/parallel.h"
#include "libavd/pipeline/depth.h"

namespace avd::pipeline {
using nlohmann::json;

double Calibration::For(const std::string& device, const std::string& material) const {
  double t = t_hw_s;
  if (auto it = device_t_hw_s.find(device); it != device_t_hw_s.end()) t = it->second;
  if (auto it = material_offset_s.find(material); it != material_offset_s.end()) t += it->second;
  return t;
}

double Calibration::DriftPpm(const std::string& device) const {
  const auto it = device_drift_ppm.find(device);
  return it == device_drift_ppm.end() ? drift_ppm : it->second;
}

double Calibration::OffsetAt(const std::string& device, const std::string& material,
                             double t_s) const {
  return For(device, material) + DriftPpm(device) * 1e-6 * (t_s - t_ref_s);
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
          {"onset_delay_s", onset_delay_s},
          {"drift_ppm", drift_ppm},
          {"t_ref_s", t_ref_s},
          {"devices_drift_ppm", device_drift_ppm}};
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
  c.drift_ppm = j.value("drift_ppm", 0.0);
  c.t_ref_s = j.value("t_ref_s", 0.0);
  if (j.contains("devices_drift_ppm"))
    c.device_drift_ppm = j["devices_drift_ppm"].get<std::map<std::string, double>>();
  return c;
}

void PipelineOptions::Check() const {
  CheckOption(min_range_m >= 0 && max_range_m > min_range_m, "pipeline",
              "range window must satisfy 0 <= min < max");
  CheckOption(readout_s >= 0, "pipeline", "readout_s must be >= 0");
  CheckOption(threads >= 0, "pipeline", "threads must be >= 0 (0: one per hardware thread)");
  CheckOption(
      object_size_min_m >= 0 && (object_size_max_m == 0 || object_size_max_m >= object_size_min_m),
      "pipeline",
      "object sizes must satisfy 0 <= object_size_min_m <= object_size_max_m (max 0: off)");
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
// Boxes at I_e overlapping this much are one object (the frame level's boxes of one object
// from two tracks' starts differ by the frames between their I_e).
constexpr double kSameObjectIoU = 0.25;
// Sounds a turn may hear in its window, and how deep the search before and after picks goes.
constexpr int kSoundsPerTurn = 8;
constexpr int kHearDepth = 4;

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
  bool on_track = false;  // the window is its track's expected arrival (BounceCheck)
  // The onsets heard in [wb, we] (Hear), kept while the window stays: the second assignment
  // after BounceCheck listens again only in the windows it narrowed.
  std::vector<Onset> heard;
  bool heard_ok = false;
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
  double drift = 0;    // the audio clock's drift (s a second), Calibration::DriftPpm
  double t_mid_s = 0;  // where t_hw holds: the sequence's middle

  bool Taken(double t) const {
    return std::any_of(taken.begin(), taken.end(),
                       [&](double x) { return std::abs(x - t) < kSameSoundS; });
  }
  // Within the detector's refractory span after a sound a turn took: that sound's ringing.
  bool InTail(double t) const {
    const double tail_s = 1e-3 * onset.options().refractory_ms;
    return std::any_of(taken.begin(), taken.end(),
                       [&](double x) { return t > x && t - x <= tail_s; });
  }
  void Note(const std::string& note) const {
    for (auto& [interp, res] : *out) res.notes.push_back(note);
  }
  Onset Listen(double from_s, double to_s) const {
    return onset.Detect(seq.audio, seq.audio_rate, seq.audio_t0_s, from_s, to_s);
  }
};

// Two turns of two tracks (a fragment beside the object makes a track of its own) that the frame
// level put on one object within the visual level's min_separation_s are one contact: the one
// the visual level scored higher stands.
std::vector<Turn> OnePerContact(const SequenceRun& run, std::vector<Turn> turns) {
  std::stable_sort(turns.begin(), turns.end(),
                   [](const Turn& a, const Turn& b) { return a.c->score > b.c->score; });
  std::vector<Turn> kept;
  for (Turn& t : turns) {
    const bool same = std::any_of(kept.begin(), kept.end(), [&](const Turn& k) {
      return std::abs(k.f.t_e_s - t.f.t_e_s) < run.o.visual.min_separation_s &&
             BoxIoU(k.f.box_e, t.f.box_e) >= kSameObjectIoU;
    });
    if (same) {
      run.Note(StrCat("visual turn at ", t.f.t_e_s, " s dropped: the object of a stronger turn"));
      continue;
    }
    kept.push_back(std::move(t));
  }
  std::sort(kept.begin(), kept.end(),
            [](const Turn& a, const Turn& b) { return a.f.t_e_s < b.f.t_e_s; });
  return kept;
}

// The ranges a turn's sound may come from: the options' window, narrowed by the object's
// apparent size where the focal length is known (RangeFromApparentSize).
std::pair<double, double> RangePrior(const SequenceRun& run, const cv::Rect& box_e) {
  const PipelineOptions& o = run.o;
  if (!(run.seq.focal_px > 0) || o.object_size_max_m <= 0 || run.seq.frames.empty())
    return {o.min_range_m, o.max_range_m};
  const cv::Point2d pp = run.seq.principal_px.value_or(
      cv::Point2d(0.5 * run.seq.frames[0].cols - 0.5, 0.5 * run.seq.frames[0].rows - 0.5));
  const auto [lo, hi] =
      RangeFromApparentSize(box_e, run.seq.focal_px, pp, o.object_size_min_m, o.object_size_max_m);
  const double near_m = std::clamp(lo, o.min_range_m, o.max_range_m);
  const double far_m = std::clamp(hi, near_m, o.max_range_m);
  if (far_m < o.max_range_m) {
    run.Note(StrCat("turn at ", box_e.x, ",", box_e.y, " (", box_e.width, "x", box_e.height,
                    " px): range prior ", near_m, "-", far_m, " m from its apparent size"));
  }
  return {near_m, far_m};
}

// Frame level for every visual turn, with the window its sound must arrive in.
std::vector<Turn> LocalizeTurns(const SequenceRun& run, const std::vector<VisualCandidate>& visual,
                                const Foreground& fg) {
  const FrameLocalizer frame(run.o.frame);
  const ContactTimer timer(run.o.ms);
  const double lo_hw = run.cal.calibrated ? run.t_hw : run.o.uncalibrated_t_hw_min_s;
  const double hi_hw = run.cal.calibrated ? run.t_hw : run.o.uncalibrated_t_hw_max_s;
  std::vector<Turn> turns;
  std::vector<FrameLevelResult> located(visual.size());
  auto locate = [&](size_t i) {
    located[i] = frame.Localize(run.seq, fg, visual[i]);
    if (located[i].ok) located[i] = timer.Rebracket(run.seq, located[i]);
  };
  ParallelChunks(visual.size(), run.o.threads, [&](size_t begin, size_t end) {
    for (size_t i = begin; i < end; ++i) locate(i);
  });
  for (size_t i = 0; i < visual.size(); ++i) {
    const VisualCandidate& c = visual[i];
    FrameLevelResult& f = located[i];
    if (!f.ok) {
      run.Note(StrCat("visual turn at ", c.t_s, " s dropped: ", f.why));
      continue;
    }
    Turn t{&c, std::move(f), 0, 0, {}, false, {}, false};
    const auto [near_m, far_m] = RangePrior(run, t.f.box_e);
    t.wb = t.f.t_e_s + lo_hw + near_m / run.v - kWindowMarginS;
    t.we = t.f.t_s_s + hi_hw + far_m / run.v + kWindowMarginS;
    turns.push_back(std::move(t));
  }
  return OnePerContact(run, std::move(turns));
}

// The sounds a turn may have: every onset the detector picks in [from, to], and again before and
// after each pick (a pick over a whole window goes to the strongest sound's neighbourhood and
// would hide a weaker, earlier one).
void Hear(const SequenceRun& run, double from_s, double to_s, int depth, std::vector<Onset>* out) {
  if (to_s - from_s < kSameSoundS || depth >= kHearDepth ||
      out->size() >= static_cast<size_t>(kSoundsPerTurn)) {
    return;
  }
  const Onset on = run.Listen(from_s, to_s);
  if (on.confidence <= 0) return;
  // The detector reads on past the window's edges (its refinement looks back, its excursions
  // may end beyond): a pick outside is a sound before or after the window, not in it.
  if (on.t_s > to_s) {
    Hear(run, from_s, to_s - kSameSoundS, depth + 1, out);
    return;
  }
  if (on.t_s < from_s) {
    Hear(run, from_s + kSameSoundS, to_s, depth + 1, out);
    return;
  }
  out->push_back(on);
  Hear(run, from_s, on.t_s - kSameSoundS, depth + 1, out);
  Hear(run, on.t_s + kSameSoundS, to_s, depth + 1, out);
}

// Every turn gets its own sound, all at once (several objects falling, paper §V): as many turns
// as can be given a distinct sound in their windows get one (the costs below say in what order
// the rest is decided). One turn's own reading of a sound is kept (the first: over the widest
// window); sounds within kSameSoundS are one.
void AssignSounds(SequenceRun& run, std::vector<Turn>& turns) {
  std::vector<double> sounds, strength_db;
  std::vector<std::vector<std::pair<size_t, Onset>>> heard(turns.size());
  for (size_t i = 0; i < turns.size(); ++i) {
    Turn& t = turns[i];
    if (!t.heard_ok) {
      t.heard.clear();
      Hear(run, t.wb, t.we, 0, &t.heard);
      t.heard_ok = true;
    }
    for (const Onset& on : t.heard) {
      size_t k = 0;
      while (k < sounds.size() && std::abs(sounds[k] - on.t_s) >= kSameSoundS) ++k;
      if (k == sounds.size()) {
        sounds.push_back(on.t_s);
        strength_db.push_back(on.strength_db);
      }
      strength_db[k] = std::max(strength_db[k], on.strength_db);
      heard[i].emplace_back(k, on);
    }
  }
  // A jump in the ringing of a sound at least as strong, within the detector's refractory span
  // after it, is that sound's tail, not an impact of its own (the detector's own rule over the
  // whole track; picks in narrow windows can start inside a tail).
  const double tail_s = 1e-3 * run.onset.options().refractory_ms;
  std::vector<bool> tail(sounds.size(), false);
  for (size_t k = 0; k < sounds.size(); ++k) {
    for (size_t j = 0; j < sounds.size(); ++j) {
      const double after = sounds[k] - sounds[j];
      tail[k] = tail[k] || (after > 0 && after <= tail_s && strength_db[j] >= strength_db[k]);
    }
  }
  // Columns: the sounds, then one "no sound" per turn. A sound outweighs any delay, and a sound
  // where a turn's track expects it outweighs two elsewhere (the track's other bounces vouch for
  // it). Among the choices that give as many turns a sound: each turn's own pick over its whole
  // window first (the detector's rule: the earliest sound near the strongest, past weaker
  // knocks), then the least squared delays (ms²), i.e. time order (for turns t1 < t2 and sounds
  // s1 < s2, the crossed choice costs 2 (s2 − s1)(t2 − t1) more; plain delays would cost the
  // same either way).
  // Which turns get the sounds, where not all can: the higher visual scores (kScore × score;
  // it does not change which sound a turn gets).
  constexpr double kHeard = -1e9, kOnTrack = -3e9, kOwnPick = -1e6, kScore = -2e5;
  constexpr double kBarred = 1e12;
  const size_t n = turns.size(), m = sounds.size();
  std::vector<std::vector<double>> cost(n, std::vector<double>(m + n, kBarred));
  for (size_t i = 0; i < n; ++i) {
    cost[i][m + i] = 0;
    for (size_t r = 0; r < heard[i].size(); ++r) {
      const auto& [k, on] = heard[i][r];
      if (tail[k]) continue;
      const double delay_ms = 1e3 * (on.t_s - turns[i].f.t_e_s);
      cost[i][k] = std::min(cost[i][k], (turns[i].on_track ? kOnTrack : kHeard) +
                                            kScore * turns[i].c->score + (r == 0 ? kOwnPick : 0.0) +
                                            delay_ms * delay_ms);
    }
  }
  const std::vector<int> pick = MinCostAssignment(cost);
  for (size_t i = 0; i < n; ++i) {
    const size_t k = static_cast<size_t>(pick[i]);
    for (const auto& [s, on] : heard[i]) {  // the first reading: of the widest window
      if (s == k && turns[i].on.confidence <= 0) turns[i].on = on;
    }
    if (turns[i].on.confidence > 0) {
      run.taken.push_back(turns[i].on.t_s);
    } else {
      run.Note(StrCat("visual turn at ", turns[i].f.t_e_s, " s has no sound in its window",
                      heard[i].empty() ? "" : " that another turn did not take"));
    }
  }
}

// Bounce consistency for one track's turns (one object landing at nearly one place): the range
// that explains most of them stands, and every turn of the track must then hear its sound near
// the arrival that range gives.
class BounceCheck {
 public:
  explicit BounceCheck(SequenceRun& run)
      : run_(run), delay_(run.cal.OnsetDelay(run.seq.material)) {}

  // `heard`: the track's turns that have a sound; `all`: every turn of the track. Narrows each
  // one's window to its expected arrival; true when a sound it had lies outside, or it had none.
  bool Reconcile(const std::vector<Turn*>& heard, const std::vector<Turn*>& all) {
    const double ref_m = Reference(heard);
    bool changed = false;
    for (Turn* t : all) {
      const double tol_s = ToleranceM(ref_m, *t) / run_.v;
      const double expect = Expected(*t, ref_m);
      t->wb = std::max(t->wb, expect - tol_s);
      t->we = std::min(t->we, expect + tol_s);
      t->on_track = true;
      t->heard_ok = false;  // a new window: listen again
      changed = changed || t->on.confidence <= 0;
      if (t->on.confidence > 0 && (t->on.t_s < t->wb || t->on.t_s > t->we)) {
        run_.Note(StrCat("visual turn at ", t->f.t_e_s, " s: its sound gave ",
                         RangeOf(*t, t->on.t_s), " m but its track's other bounces ", ref_m,
                         " m; listened again near the expected arrival"));
        changed = true;
      }
    }
    return changed;
  }

 private:
  // Each turn's sound, taken as right, says where the others' should be. The reference is the
  // turn that explains most of them, as picked or heard again near their expected arrival (a
  // wrong pick among several bounces is outvoted; a knock that drowned one impact explains no
  // other bounce); the strongest sound among equals. Its range.
  double Reference(const std::vector<Turn*>& ts) const {
    size_t ref = 0;
    int ref_explained = -1;
    for (size_t c = 0; c < ts.size(); ++c) {
      const double cand_m = RangeOf(*ts[c], ts[c]->on.t_s);
      int explained = 0;
      for (size_t k = 0; k < ts.size(); ++k) {
        if (k != c) explained += Explains(*ts[k], cand_m);
      }
      if (explained > ref_explained ||
          (explained == ref_explained && ts[c]->on.strength_db > ts[ref]->on.strength_db)) {
        ref = c;
        ref_explained = explained;
      }
    }
    return RangeOf(*ts[ref], ts[ref]->on.t_s);
  }
  // Coarse ranges from the middle of each bracket: within half a frame of sound travel.
  double RangeOf(const Turn& t, double t_audio) const {
    return RangeFromTimes(0.5 * (t.f.t_e_s + t.f.t_s_s), t_audio - delay_, run_.t_hw,
                          run_.seq.temperature_c);
  }
  double ToleranceM(double ref_m, const Turn& t) const {
    return run_.o.bounce_range_tolerance * ref_m + 1.0 + run_.v * (t.f.t_s_s - t.f.t_e_s);
  }
  double Expected(const Turn& t, double ref_m) const {
    return 0.5 * (t.f.t_e_s + t.f.t_s_s) + run_.t_hw + delay_ + ref_m / run_.v;
  }
  // Whether `t` has the sound it should if its track lies ref_m away: its own pick agrees, or a
  // sound that no other turn took is heard near the expected arrival.
  bool Explains(const Turn& t, double ref_m) const {
    const double tol_m = ToleranceM(ref_m, t);
    if (std::abs(RangeOf(t, t.on.t_s) - ref_m) <= tol_m) return true;
    const double tol_s = tol_m / run_.v;
    const double expect = Expected(t, ref_m);
    const Onset again = run_.Listen(expect - tol_s, expect + tol_s);
    return again.confidence > 0 && !run_.Taken(again.t_s) && !run_.InTail(again.t_s);
  }

  SequenceRun& run_;
  double delay_;
};

// Tracks with two or more heard turns fix the windows of all their turns; where that moved a
// sound out of its window, every turn is given its sound again (a sound one turn gives up may be
// another object's).
void ReconcileBounces(SequenceRun& run, std::vector<Turn>& turns) {
  std::map<int, std::vector<Turn*>> heard, all;
  for (Turn& t : turns) {
    all[t.c->track].push_back(&t);
    if (t.on.confidence > 0) heard[t.c->track].push_back(&t);
  }
  BounceCheck check(run);
  bool changed = false;
  for (auto& [track, ts] : heard) {
    if (ts.size() >= 2) changed = check.Reconcile(ts, all[track]) || changed;
  }
  if (!changed) return;
  run.taken.clear();
  for (Turn& t : turns) t.on = Onset{};
  AssignSounds(run, turns);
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
      // At low fps the ms level may put the contact later in its bracket than the sound heard
      // allows (a range under min_range_m, even negative: seed 23 at 30 fps, -0.05 and -0.28 m):
      // the physical bound wins.
      e.t_video_s = std::min(e.t_video_s, LatestContact(e.t_audio_s, run.t_hw, run.o.min_range_m,
                                                        run.seq.temperature_c));
      // The offset at this contact: the sequence's, and the audio clock's drift since t_ref.
      e.t_hw_s = run.t_hw + run.drift * (e.t_video_s - run.t_mid_s);
      e.drift_s = run.drift * (e.t_video_s - run.cal.t_ref_s);
      e.range_m = RangeFromTimes(e.t_video_s, e.t_audio_s, e.t_hw_s, run.seq.temperature_c);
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
// Where each turn's object is in the frames after its track ends (followed on demand: the model's
// windows start up to a few hundred ms after the contact they hear).
class TurnPositions {
 public:
  TurnPositions(const SequenceRun& run, const Foreground& fg, const std::vector<Turn>& turns)
      : run_(run), fg_(fg), turns_(turns), after_(turns.size()), followed_to_(turns.size(), -1) {}

  // How far (pixels) an object seen at `frame` lies from turn k's object there (from its nearest
  // known frame where it was lost before).
  double Distance(size_t k, int frame, const cv::Point2d& centroid) {
    const TrackedObject& tr = turns_[k].f.track;
    if (!tr.frames.empty() && frame > tr.frames.back() && frame > followed_to_[k]) {
      const auto more = FollowTrack(run_.seq, fg_, run_.o.frame, tr, frame);
      after_[k] = more;
      followed_to_[k] = frame;
    }
    double best = std::numeric_limits<double>::infinity();
    int best_gap = 1 << 30;
    auto consider = [&](int f, const cv::Point2d& c) {
      const int gap = std::abs(f - frame);
      if (gap < best_gap) {
        best_gap = gap;
        best = cv::norm(c - centroid);
      }
    };
    for (size_t j = 0; j < tr.frames.size(); ++j) consider(tr.frames[j], tr.centroid[j]);
    for (const auto& [f, c] : after_[k]) consider(f, c);
    return best;
  }

 private:
  const SequenceRun& run_;
  const Foreground& fg_;
  const std::vector<Turn>& turns_;
  std::vector<std::vector<std::pair<int, cv::Point2d>>> after_;
  std::vector<int> followed_to_;
};

// A sound heard in a model event's windows, with the objects of the windows that hold its onset.
struct ModelSound {
  Onset on;
  // The best relevance of the windows that hold this onset (5 ms from their ends, as the pairs
  // were cut) and no other sound heard: a window that also holds another impact is relevant for
  // that one; without such a window, half the best of all that hold it.
  double relevance = 0;
  std::vector<std::pair<int, cv::Point2d>> objects;  // (frame, centroid) of those windows
};

// Every sound in the runs of relevant windows (Hear: the detector's pick over a run, then again
// before and after it: a run may hold several impacts, a loud tail bridging them), listening 30
// ms past the run's end so that an onset near it rings long enough to be heard.
std::vector<Onset> RunSounds(const SequenceRun& run, const std::vector<ModelEvent>& events) {
  std::vector<Onset> out;
  for (const ModelEvent& e : events) {
    std::vector<Onset> heard;
    Hear(run, e.begin_s, e.end_s + 0.030, 0, &heard);
    for (const Onset& on : heard) {
      if (on.t_s < e.begin_s || on.t_s >= e.end_s) continue;
      if (std::none_of(out.begin(), out.end(),
                       [&](const Onset& o) { return std::abs(o.t_s - on.t_s) < kSameSoundS; }))
        out.push_back(on);
    }
  }
  // A jump within the detector's refractory span after a sound at least as strong is that
  // sound's tail (AssignSounds' rule).
  const double tail_s = 1e-3 * run.onset.options().refractory_ms;
  std::vector<Onset> kept;
  for (const Onset& on : out) {
    if (std::none_of(out.begin(), out.end(), [&](const Onset& o) {
          return on.t_s - o.t_s > 0 && on.t_s - o.t_s <= tail_s && o.strength_db >= on.strength_db;
        }))
      kept.push_back(on);
  }
  return kept;
}

std::vector<ModelSound> ModelSounds(const SequenceRun& run, const std::vector<ModelEvent>& events) {
  const std::vector<Onset> heard = RunSounds(run, events);
  const double window_s = static_cast<double>(contract::kMavnetAudioSamples) / run.seq.audio_rate;
  constexpr double kGuardS = 0.005;
  std::vector<ModelSound> out;
  for (const Onset& on : heard) {
    ModelSound m{on, 0, {}};
    double any = 0;
    std::vector<const ModelWindow*> own, all;
    for (const ModelEvent& e : events) {
      for (const ModelWindow& w : e.windows) {
        if (on.t_s < w.t_s || on.t_s >= w.t_s + window_s) continue;
        all.push_back(&w);
        any = std::max(any, w.relevance);
        const bool alone = std::none_of(heard.begin(), heard.end(), [&](const Onset& o) {
          return std::abs(o.t_s - on.t_s) >= kSameSoundS && o.t_s >= w.t_s &&
                 o.t_s < w.t_s + window_s;
        });
        if (alone && on.t_s >= w.t_s + kGuardS && on.t_s < w.t_s + window_s - kGuardS) {
          own.push_back(&w);
          m.relevance = std::max(m.relevance, w.relevance);
        }
      }
    }
    if (own.empty()) m.relevance = 0.5 * any;
    for (const ModelWindow* w : own.empty() ? all : own) {
      cv::Point2d c;
      cv::Rect box;
      if (ModelObject(*w, run.seq.frames[0].size(), nullptr, &c, &box))
        m.objects.emplace_back(w->frame, c);
    }
    if (any > 0) out.push_back(std::move(m));
  }
  return out;
}

// The model's sounds given to turns all at once (MinCostAssignment): a sound may go to a turn
// whose sound window holds it, at the cost of how far the model's object (in the windows that
// hold the onset) passes from the turn's object, in units of `gate` (35 % of the frame height,
// at most 2), plus 2 x (1 - the sound's relevance), plus half the square of where the sound lies
// in the turn's window (0 at its start, 1 at its end: the physics' time order, AssignSounds'
// least squared delays, as the last word); a sound left without costs more than any turn, so as
// many as can be are paired. Measured on the bench's augmented test split (60 sequences, 163
// scored events): without the time term 12 events got another's sound (AbsRel 37 %), with it
// AbsRel 6.2 % (the pipeline's timing-only pairing: 9.2 %), recall 91.4 % either way.
std::vector<Turn> PairModelEvents(SequenceRun& run, const Foreground& fg,
                                  const std::vector<Turn>& turns,
                                  const std::vector<ModelEvent>& events) {
  const std::vector<ModelSound> sounds = ModelSounds(run, events);
  TurnPositions where(run, fg, turns);
  const size_t n = sounds.size(), m = turns.size();
  if (n == 0) return {};
  constexpr double kNo = 1e6, kAlone = 5.0;
  const double gate = std::max(0.35 * run.seq.frames[0].rows, 12.0);
  std::vector<std::vector<double>> cost(n, std::vector<double>(m + n, kNo));
  for (size_t i = 0; i < n; ++i) {
    const ModelSound& s = sounds[i];
    cost[i][m + i] = kAlone;
    for (size_t k = 0; k < m; ++k) {
      if (s.on.t_s < turns[k].wb || s.on.t_s > turns[k].we) continue;
      double d = s.objects.empty() ? gate : std::numeric_limits<double>::infinity();
      for (const auto& [frame, c] : s.objects) d = std::min(d, where.Distance(k, frame, c));
      const double delay = (s.on.t_s - turns[k].wb) / std::max(1e-3, turns[k].we - turns[k].wb);
      cost[i][k] = std::min(2.0, d / gate) + 2.0 * (1.0 - s.relevance) + 0.5 * delay * delay;
    }
  }
  const std::vector<int> col = MinCostAssignment(cost);

  std::vector<Turn> out;
  for (size_t i = 0; i < n; ++i) {
    const auto k = static_cast<size_t>(col[i]);
    if (k >= m) {
      run.Note(StrCat("model event: the sound at ", sounds[i].on.t_s, " s fits no visual turn"));
      continue;
    }
    Turn t = turns[k];
    t.on = sounds[i].on;
    t.on.confidence = std::min(t.on.confidence, sounds[i].relevance);
    run.taken.push_back(t.on.t_s);
    out.push_back(std::move(t));
  }
  std::sort(out.begin(), out.end(),
            [](const Turn& a, const Turn& b) { return a.f.t_e_s < b.f.t_e_s; });
  return out;
}
}  // namespace

// Paper §IV: visual turns (event level) → frame level → each turn's sound → bounce
// consistency → ms level and range.
std::map<Interp, PipelineResult> Pipeline::RunStages(const Sequence& seq, const Calibration& cal,
                                                     const std::vector<Interp>& interps,
                                                     const EventModel* model,
                                                     const EventScanOptions* scan) const {
  std::map<Interp, PipelineResult> out;
  for (Interp i : interps) out[i] = PipelineResult{};
  if (seq.frames.size() < 6 || seq.audio.empty()) return out;
  CheckInputs(seq);
  const Foreground fg(seq.frames, o_.foreground, seq.pts_s, o_.threads);
  const std::vector<VisualCandidate> visual =
      VisualEventDetector(o_.visual).Detect(seq, fg, o_.threads);
  const OnsetDetector onset(o_.onset);
  const std::vector<AudioCandidate> audio =
      onset.Candidates(seq.audio, seq.audio_rate, seq.audio_t0_s);
  // The offset at the sequence's middle (the sound windows' centre); each event adds the drift
  // between there and its own contact.
  const double t_mid_s = 0.5 * (seq.pts_s.front() + seq.pts_s.back());
  SequenceRun run{seq,
                  o_,
                  cal,
                  onset,
                  SpeedOfSound(seq.temperature_c),
                  cal.OffsetAt(seq.device, seq.material, t_mid_s),
                  {},
                  &out};
  run.drift = cal.DriftPpm(seq.device) * 1e-6;
  run.t_mid_s = t_mid_s;
  if (!(std::isfinite(run.t_hw) && std::abs(run.t_hw) <= 10)) {
    throw Error("pipeline", StrCat("the device offset t_hw ", run.t_hw, " s for ", seq.device,
                                   " is not a clock offset (at most 10 s)"));
  }
  for (auto& [interp, res] : out) {
    res.visual_candidates = static_cast<int>(visual.size());
    res.audio_candidates = static_cast<int>(audio.size());
  }
  std::vector<Turn> turns = LocalizeTurns(run, visual, fg);
  if (model) {
    Emit(run, PairModelEvents(run, fg, turns, model->Scan(seq, *scan)));
    return out;
  }
  AssignSounds(run, turns);
  if (o_.bounce_range_tolerance > 0) ReconcileBounces(run, turns);
  Emit(run, turns);
  return out;
}

std::map<Interp, PipelineResult> Pipeline::RunAll(const Sequence& seq, const Calibration& cal,
                                                  const std::vector<Interp>& interps) const {
  return RunStages(seq, cal, interps, nullptr, nullptr);
}

std::map<Interp, PipelineResult> Pipeline::RunAllWithEventModel(
    const Sequence& seq, const Calibration& cal, const std::vector<Interp>& interps,
    const EventModel& model, const EventScanOptions& scan) const {
  return RunStages(seq, cal, interps, &model, &scan);
}

}  // namespace avd::pipeline
