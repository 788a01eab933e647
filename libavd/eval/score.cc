#include "libavd/eval/score.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "libavd/core/error.h"
#include "libavd/core/json.h"
#include "libavd/core/stats.h"
#include "libavd/dataset/reader.h"
#include "libavd/pipeline/depth.h"
#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/sequence.h"

namespace avd::eval {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "eval.score";
const double kNaN = std::numeric_limits<double>::quiet_NaN();

json Stats(const std::vector<double>& errs_ms) {
  std::vector<double> a;
  a.reserve(errs_ms.size());
  for (double e : errs_ms) a.push_back(std::abs(e));
  json cdf = json::array();
  for (double ms : {0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0}) {
    const double share = a.empty() ? 0.0
                                   : static_cast<double>(std::count_if(
                                         a.begin(), a.end(), [&](double x) { return x <= ms; })) /
                                         a.size();
    cdf.push_back({ms, share});
  }
  const auto num = avd::json::NumberOrNull;
  return {{"n", errs_ms.size()},
          {"median_abs_ms", num(Median(a))},
          {"mean_abs_ms", num(Mean(a))},
          {"p90_abs_ms", num(Percentile(a, 90))},
          {"median_ms", num(Median(errs_ms))},
          {"cdf", cdf},
          {"errors_ms", errs_ms}};
}

// The frames around t in every n-th frame of `pts` (n from the group's fps): what a pipeline at
// that fps can bracket the contact with.
std::pair<double, double> Bracket(const std::vector<double>& pts, double fps, double t, double lo,
                                  double hi) {
  const size_t n = static_cast<size_t>(pipeline::SubsampleStep(pts, fps));
  if (n == 1) return {lo, hi};
  double a = lo, b = hi;
  for (size_t i = 0; i < pts.size(); i += n) {
    if (pts[i] <= t) a = pts[i];
    if (pts[i] > t) {
      b = pts[i];
      break;
    }
  }
  return {a, b};
}

struct Pair {
  const Prediction* p = nullptr;
  const TruthEvent* t = nullptr;
  const SequenceTruth* s = nullptr;
  bool found = false;
  double iou = -1;
  bool in_bracket = true;         // with the slack
  bool in_bracket_strict = true;  // without
  bool found_strict = false;
};
}  // namespace

void ScoreOptions::Check() const {
  CheckOption(RangeBins::Valid(bins_m), kComponent,
              "bins_m must be finite, ascending edges in metres");
  CheckOption(iou_min >= 0 && iou_min <= 1 && match_window_s > 0 && bracket_slack_frac >= 0 &&
                  bracket_slack_frac < 0.5,
              kComponent, "bad iou_min, match_window_s or bracket_slack_frac (in [0, 0.5))");
}

GroundTruth LoadGroundTruth(const std::filesystem::path& dir, const std::string& split) {
  GroundTruth g;
  g.dataset = dir.string();
  g.split = split;
  dataset::SplitReader rd(dir, split);
  const std::vector<dataset::EventRecord> events = rd.Events();
  for (const std::string& id : rd.ids()) {
    SequenceTruth s;
    s.id = id;
    const json at = rd.Attrs(id);
    s.material = at.value("material", "");
    s.range_m = at["range_m"].is_number() ? at["range_m"].get<double>() : kNaN;
    s.zed_range_m = at.contains("zed_range_m") && at["zed_range_m"].is_number()
                        ? at["zed_range_m"].get<double>()
                        : kNaN;
    std::vector<const dataset::EventRecord*> mine, labelled;
    for (const auto& e : events) {
      if (e.sequence == id) (e.truth ? mine : labelled).push_back(&e);
    }
    // An augmented sequence of real recordings has no truth but several objects, each with the
    // labeller's events (docs/dataset.md, "Masks of real recordings"): scored against those.
    if (mine.empty() && at.contains("paste_sources")) mine = labelled;
    if (!mine.empty()) {
      // Only what scoring needs: the PTS and the masks around each event (not the audio, not
      // every frame's mask).
      s.pts_s = rd.Pts(id);
      for (const dataset::EventRecord* e : mine) {
        TruthEvent t;
        static_cast<dataset::EventRecord&>(t) = *e;
        t.timed = true;
        t.t_frame_e_s = s.pts_s.at(static_cast<size_t>(e->frame_e));
        t.t_frame_s_s = s.pts_s.at(static_cast<size_t>(e->frame_s));
        // Frames a lower-fps run may name as I_e (30 fps: up to 8 source frames earlier).
        for (auto& [k, m] : rd.Masks(id, e->frame_e - 10, e->frame_s + 2)) {
          // Only this event's object (augmented sequences hold several, by label).
          cv::Mat m255 = m == e->mask_label;  // 255 where it is, 0 elsewhere
          if (k == e->frame_e) t.mask = m255;
          t.masks_near.emplace(k, std::move(m255));
        }
        s.events.push_back(std::move(t));
      }
    } else {
      // A real recording: one collision at the anchor, known by its lidar range only.
      TruthEvent t;
      t.sequence = id;
      t.range_m = s.range_m;
      t.material = s.material;
      t.object = at.value("object", "");
      s.events.push_back(t);
    }
    g.sequences.push_back(std::move(s));
  }
  return g;
}

namespace {
using Csv = std::vector<std::vector<std::string>>;

const std::vector<std::string> kCsvHeader = {"method",
                                             "fps",
                                             "interp",
                                             "sequence",
                                             "event",
                                             "material",
                                             "bin",
                                             "audible",
                                             "visible",
                                             "matched",
                                             "found",
                                             "iou",
                                             "t_video_true_s",
                                             "t_video_pred_s",
                                             "video_err_ms",
                                             "t_audio_true_s",
                                             "t_audio_pred_s",
                                             "audio_err_ms",
                                             "range_true_m",
                                             "range_pred_m",
                                             "abs_err_m",
                                             "rel_err",
                                             "drift_s",
                                             "range_no_drift_m"};

// Found (Table IV): the mask (or box) overlaps and the time lies in the true bracket. The mask
// is compared with the truth at the frame the prediction names as I_e.
void Classify(const SequenceTruth& s, const ScoreOptions& o, Pair* pr) {
  const auto near = pr->t->masks_near.find(pr->p->frame_e);
  const cv::Mat& tmask = near != pr->t->masks_near.end() ? near->second : pr->t->mask;
  if (!tmask.empty() && !pr->p->mask.empty())
    pr->iou = pipeline::MaskIoU(pr->p->mask, tmask);  // a mask of the wrong size overlaps nothing
  else if (pr->t->bbox.area() > 0 && pr->p->bbox.area() > 0)
    pr->iou = pipeline::BoxIoU(pr->p->bbox, pr->t->bbox);
  if (pr->t->truth) {
    // A prediction without a time cannot lie in the bracket.
    pr->in_bracket = pr->in_bracket_strict = false;
    if (std::isfinite(pr->p->t_video_s)) {
      const auto [a, b] =
          Bracket(s.pts_s, pr->p->fps, pr->t->t_video_s, pr->t->t_frame_e_s, pr->t->t_frame_s_s);
      const double slack = o.bracket_slack_frac * (b - a);
      pr->in_bracket = pr->p->t_video_s >= a - slack && pr->p->t_video_s <= b + slack;
      pr->in_bracket_strict = pr->p->t_video_s >= a && pr->p->t_video_s <= b;
    }
  }
  // Where the truth has a mask or a box, the prediction must overlap it (no mask and no box
  // overlaps nothing); only truth without either is matched on time alone.
  const bool truth_has_region = !tmask.empty() || pr->t->bbox.area() > 0;
  pr->found = (truth_has_region ? pr->iou > o.iou_min : true) && pr->in_bracket;
  pr->found_strict = pr->found && pr->in_bracket_strict;
}

// Pairs one sequence's predictions with its truth events, each at most once: by time where both
// have times (closest first, within the match window), else by confidence in order.
void MatchSequence(const SequenceTruth& s, const std::vector<const Prediction*>& ps,
                   const ScoreOptions& o, std::vector<Pair>* pairs,
                   std::vector<const Prediction*>* unmatched) {
  struct Cand {
    double cost;
    size_t p, t;
  };
  std::vector<Cand> cands;
  for (size_t i = 0; i < ps.size(); ++i) {
    for (size_t k = 0; k < s.events.size(); ++k) {
      const TruthEvent& t = s.events[k];
      if (t.timed && std::isfinite(ps[i]->t_video_s)) {
        const double d = std::abs(ps[i]->t_video_s - t.t_video_s);
        if (d <= o.match_window_s) cands.push_back({d, i, k});
      } else {
        cands.push_back({1e3 - ps[i]->confidence + static_cast<double>(k), i, k});
      }
    }
  }
  std::sort(cands.begin(), cands.end(),
            [](const Cand& a, const Cand& b) { return a.cost < b.cost; });
  std::vector<bool> used(ps.size(), false), tused(s.events.size(), false);
  for (const Cand& c : cands) {
    if (used[c.p] || tused[c.t]) continue;
    used[c.p] = tused[c.t] = true;
    Pair pr;
    pr.p = ps[c.p];
    pr.t = &s.events[c.t];
    pr.s = &s;
    Classify(s, o, &pr);
    pairs->push_back(pr);
  }
  for (size_t i = 0; i < ps.size(); ++i) {
    if (!used[i]) unmatched->push_back(ps[i]);
  }
}

// Predicted and true ranges of a set of events.
struct RangePairs {
  std::vector<double> pred, truth;
  void Add(double p, double t) {
    pred.push_back(p);
    truth.push_back(t);
  }
  json Metrics() const { return ComputeDepthMetrics(pred, truth).ToJson(); }
};

// One group (method × fps × interp), aggregated before anything is rendered.
struct GroupScore {
  std::string method, interp;
  double fps = 0;
  std::vector<Pair> pairs;
  std::vector<const Prediction*> unmatched;
  int predicted = 0;
  // Depth over every matched scorable (audible and visible) event, found or not (a wrong mask
  // still gives a range); events heard too faintly or seen outside the frames apart.
  RangePairs all, inaudible;
  std::map<std::string, RangePairs> by_bin, by_material;
  std::vector<double> video_err_ms, audio_err_ms;
  // Where the predictions carry an audio clock drift term (issue 17): the scorable events'
  // ranges without it, beside `all`'s with it.
  RangePairs with_drift, no_drift;
  int found = 0, found_audible = 0, found_scorable = 0, found_strict = 0, found_scorable_strict = 0;
};

// The range a prediction would give without its drift term: t_hw less drift_s, so the range
// grows by drift_s · (1/v − 1/c)⁻¹ (paper §III).
double RangeNoDrift(const Prediction& p, const TruthEvent& t) {
  return p.range_m + pipeline::RangeFromTimes(0, p.drift_s, 0, t.temperature_c);
}

void Aggregate(const RangeBins& bins, GroupScore* g) {
  for (const Pair& pr : g->pairs) {
    const TruthEvent& t = *pr.t;
    g->found += pr.found;
    g->found_audible += pr.found && t.audible;
    g->found_scorable += pr.found && t.Scorable();
    g->found_strict += pr.found_strict;
    g->found_scorable_strict += pr.found_strict && t.Scorable();
    const double d = pr.p->range_m, r = t.range_m;
    if (!t.Scorable()) {
      g->inaudible.Add(d, r);
      continue;
    }
    g->all.Add(d, r);
    g->by_bin[bins.NameOf(r)].Add(d, r);
    g->by_material[t.material].Add(d, r);
    if (pr.p->drift_s != 0) {
      g->with_drift.Add(d, r);
      g->no_drift.Add(RangeNoDrift(*pr.p, t), r);
    }
    if (t.truth && std::isfinite(pr.p->t_video_s))
      g->video_err_ms.push_back((pr.p->t_video_s - t.t_video_s) * 1e3);
    if (t.truth && std::isfinite(pr.p->t_audio_s))
      g->audio_err_ms.push_back((pr.p->t_audio_s - t.t_audio_s) * 1e3);
  }
}

// Counts of the truth, the same for every group.
struct TruthCounts {
  int events = 0, audible = 0, visible = 0, scorable = 0;
};

TruthCounts CountTruth(const GroundTruth& truth) {
  TruthCounts c;
  for (const SequenceTruth& s : truth.sequences) {
    for (const TruthEvent& t : s.events) {
      ++c.events;
      c.audible += t.audible;
      c.visible += t.visible;
      c.scorable += t.Scorable();
    }
  }
  return c;
}

json Share(int part, int whole) {
  return whole ? json(static_cast<double>(part) / whole) : json(nullptr);
}

std::string MissReason(const Pair* pr, const ScoreOptions& o) {
  if (!pr) return "no prediction near it";
  if (!pr->in_bracket) {
    return std::isfinite(pr->p->t_video_s) ? "predicted time outside the true frame bracket"
                                           : "the prediction has no t_video_s";
  }
  if (pr->iou < 0) return "the prediction has no mask or box to compare";
  return StrCat("mask IoU ", pr->iou, " <= ", o.iou_min);
}

// The truth events a group did not find, in truth order, with the reason.
json Missed(const GroundTruth& truth, const GroupScore& g, const ScoreOptions& o) {
  std::map<const TruthEvent*, const Pair*> pair_of;
  for (const Pair& x : g.pairs) pair_of[x.t] = &x;
  json missed = json::array();
  for (const SequenceTruth& s : truth.sequences) {
    for (const TruthEvent& t : s.events) {
      const auto it = pair_of.find(&t);
      const Pair* pr = it == pair_of.end() ? nullptr : it->second;
      if (pr && pr->found) continue;
      missed.push_back({{"sequence", s.id},
                        {"event", t.event},
                        {"range_m", t.range_m},
                        {"material", t.material},
                        {"audible", t.audible},
                        {"visible", t.visible},
                        {"reason", MissReason(pr, o)}});
    }
  }
  return missed;
}

json DepthByBin(const RangeBins& bins, const RangePairs& all,
                std::map<std::string, RangePairs>& by_bin) {
  json depth = {{"all", all.Metrics()}};
  for (const std::string& b : bins.names()) depth[b] = by_bin[b].Metrics();
  return depth;
}

json GroupJson(const GroundTruth& truth, GroupScore& g, const TruthCounts& n, const RangeBins& bins,
               const ScoreOptions& o) {
  json materials = json::object();
  for (const auto& [m, v] : g.by_material) materials[m] = v.Metrics();
  json group = {
      {"method", g.method},
      {"fps", g.fps},
      {"interp", g.interp},
      {"depth", DepthByBin(bins, g.all, g.by_bin)},
      {"depth_inaudible", g.inaudible.Metrics()},
      {"materials", materials},
      {"events",
       {{"truth", n.events},
        {"audible", n.audible},
        {"predicted", g.predicted},
        {"matched", g.pairs.size()},
        {"found", g.found},
        {"found_audible", g.found_audible},
        {"visible", n.visible},
        {"scorable", n.scorable},
        {"found_scorable", g.found_scorable},
        {"unmatched_predictions", g.unmatched.size()},
        {"recall", Share(g.found_scorable, n.scorable)},
        {"recall_all", Share(g.found, n.events)},
        {"precision", Share(g.found, g.predicted)},
        {"bracket_slack_frac", o.bracket_slack_frac},
        {"recall_strict", Share(g.found_scorable_strict, n.scorable)},
        {"precision_strict", Share(g.found_strict, g.predicted)}}},
      {"temporal", {{"video_ms", Stats(g.video_err_ms)}, {"audio_ms", Stats(g.audio_err_ms)}}},
      {"missed", Missed(truth, g, o)}};
  if (!g.with_drift.pred.empty()) {  // over the events whose prediction has a drift term
    group["drift"] = {{"events", g.with_drift.pred.size()},
                      {"depth", g.with_drift.Metrics()},
                      {"depth_no_drift", g.no_drift.Metrics()}};
  }
  return group;
}

// events.csv: a row per matched pair, per truth event without a prediction, per unmatched
// prediction, in that order.
void GroupRows(const GroundTruth& truth, const GroupScore& g, const RangeBins& bins,
               const std::map<std::string, const SequenceTruth*>& by_id, Csv* csv) {
  const std::string fps = StrCat(g.fps);
  auto if_truth = [](const TruthEvent& t, double v) { return t.truth ? StrCat(v) : std::string(); };
  std::set<const TruthEvent*> paired;
  for (const Pair& pr : g.pairs) {
    const TruthEvent& t = *pr.t;
    const double d = pr.p->range_m, r = t.range_m;
    paired.insert(&t);
    csv->push_back({g.method,
                    fps,
                    g.interp,
                    pr.s->id,
                    StrCat(t.event),
                    t.material,
                    bins.NameOf(r),
                    t.audible ? "1" : "0",
                    t.visible ? "1" : "0",
                    "1",
                    pr.found ? "1" : "0",
                    StrCat(pr.iou),
                    if_truth(t, t.t_video_s),
                    StrCat(pr.p->t_video_s),
                    if_truth(t, (pr.p->t_video_s - t.t_video_s) * 1e3),
                    if_truth(t, t.t_audio_s),
                    StrCat(pr.p->t_audio_s),
                    if_truth(t, (pr.p->t_audio_s - t.t_audio_s) * 1e3),
                    StrCat(r),
                    StrCat(d),
                    StrCat(std::abs(d - r)),
                    StrCat(std::abs(d - r) / r),
                    StrCat(pr.p->drift_s),
                    StrCat(RangeNoDrift(*pr.p, t))});
  }
  for (const SequenceTruth& s : truth.sequences) {
    for (const TruthEvent& t : s.events) {
      if (paired.count(&t)) continue;
      csv->push_back({g.method,
                      fps,
                      g.interp,
                      s.id,
                      StrCat(t.event),
                      t.material,
                      bins.NameOf(t.range_m),
                      t.audible ? "1" : "0",
                      t.visible ? "1" : "0",
                      "0",
                      "0",
                      "",
                      if_truth(t, t.t_video_s),
                      "",
                      "",
                      if_truth(t, t.t_audio_s),
                      "",
                      "",
                      StrCat(t.range_m),
                      "",
                      "",
                      "",
                      "",
                      ""});
    }
  }
  for (const Prediction* p : g.unmatched) {
    csv->push_back({g.method,
                    fps,
                    g.interp,
                    p->sequence,
                    "",
                    by_id.at(p->sequence)->material,
                    "",
                    "",
                    "",
                    "0",
                    "0",
                    "",
                    "",
                    StrCat(p->t_video_s),
                    "",
                    "",
                    StrCat(p->t_audio_s),
                    "",
                    "",
                    StrCat(p->range_m),
                    "",
                    "",
                    StrCat(p->drift_s),
                    ""});
  }
}

// The stereo baseline (Table III's ZED SDK row): the ZED's range at each anchor; null when no
// sequence has one.
json ZedGroup(const GroundTruth& truth, const RangeBins& bins) {
  RangePairs all;
  std::map<std::string, RangePairs> by_bin;
  int missing = 0;
  for (const SequenceTruth& s : truth.sequences) {
    const double r = s.events.empty() ? s.range_m : s.events.front().range_m;
    if (!std::isfinite(s.zed_range_m)) {
      ++missing;
      continue;
    }
    all.Add(s.zed_range_m, r);
    by_bin[bins.NameOf(r)].Add(s.zed_range_m, r);
  }
  if (all.pred.empty()) return nullptr;
  return {{"method", "zed"},
          {"fps", 0},
          {"interp", "stereo"},
          {"depth", DepthByBin(bins, all, by_bin)},
          {"sequences_without_zed", missing}};
}
}  // namespace

ScoreResult Score(const GroundTruth& truth, const std::vector<Prediction>& preds,
                  const ScoreOptions& o) {
  o.Check();
  const RangeBins bins(o.bins_m, kComponent);
  std::map<std::string, const SequenceTruth*> by_id;
  for (const SequenceTruth& s : truth.sequences) by_id[s.id] = &s;
  // Groups: method × fps × interp; each sequence's predictions in their input order.
  std::map<std::tuple<std::string, double, std::string>,
           std::map<std::string, std::vector<const Prediction*>>>
      groups;
  std::map<std::tuple<std::string, double, std::string>, int> group_size;
  std::set<std::string> unknown;
  for (const Prediction& p : preds) {
    if (!by_id.count(p.sequence)) {
      unknown.insert(p.sequence);
      continue;
    }
    groups[{p.method, p.fps, p.interp}][p.sequence].push_back(&p);
    ++group_size[{p.method, p.fps, p.interp}];
  }
  ScoreResult out;
  out.csv.push_back(kCsvHeader);
  json report = {{"format", "avd-report"},
                 {"version", 1},
                 {"dataset", truth.dataset},
                 {"split", truth.split},
                 {"bins_m", o.bins_m},
                 {"bin_names", bins.names()},
                 {"sequences", truth.sequences.size()},
                 {"groups", json::array()},
                 {"notes", json::array()}};
  if (!unknown.empty()) {
    report["notes"].push_back(StrCat(
        unknown.size(), " predicted sequence id(s) are not in the split and were ignored, e.g. ",
        *unknown.begin()));
  }
  const TruthCounts counts = CountTruth(truth);
  for (const auto& [key, per_seq] : groups) {
    GroupScore g;
    std::tie(g.method, g.fps, g.interp) = key;
    g.predicted = group_size[key];
    static const std::vector<const Prediction*> kNone;
    for (const SequenceTruth& s : truth.sequences) {
      const auto it = per_seq.find(s.id);
      MatchSequence(s, it == per_seq.end() ? kNone : it->second, o, &g.pairs, &g.unmatched);
    }
    Aggregate(bins, &g);
    GroupRows(truth, g, bins, by_id, &out.csv);
    report["groups"].push_back(GroupJson(truth, g, counts, bins, o));
  }
  json zed = ZedGroup(truth, bins);
  if (!zed.is_null()) report["groups"].push_back(std::move(zed));
  out.report = std::move(report);
  return out;
}

}  // namespace avd::eval
