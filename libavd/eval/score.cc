#include "libavd/eval/score.h"

#include <algorithm>
#include <cmath>
#include <set>
#include <tuple>

#include "libavd/core/error.h"
#include "libavd/dataset/reader.h"
#include "libavd/pipeline/foreground.h"
#include "libavd/pipeline/sequence.h"

namespace avd::eval {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "eval.score";
const double kNaN = std::numeric_limits<double>::quiet_NaN();

// Two edges (the default) name the bins as the paper does; any other number counts them.
constexpr const char* kThreeBins[] = {"close", "mid", "far"};

std::string BinName(size_t k, const std::vector<double>& edges) {
  return edges.size() == 2 ? std::string(kThreeBins[k]) : StrCat("bin", k);
}

std::string Bin(double range, const std::vector<double>& edges) {
  size_t k = 0;
  while (k < edges.size() && range >= edges[k]) ++k;
  return BinName(k, edges);
}

std::vector<std::string> BinNames(const std::vector<double>& edges) {
  std::vector<std::string> out;
  for (size_t k = 0; k <= edges.size(); ++k) out.push_back(BinName(k, edges));
  return out;
}

double BoxIoU(const cv::Rect& a, const cv::Rect& b) {
  const int inter = (a & b).area();
  const int uni = a.area() + b.area() - inter;
  return uni > 0 ? static_cast<double>(inter) / uni : 0.0;
}

json Stats(const std::vector<double>& errs_ms) {
  std::vector<double> a;
  for (double e : errs_ms) a.push_back(std::abs(e));
  json cdf = json::array();
  for (double ms : {0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0}) {
    const double share = a.empty() ? 0.0
                                   : static_cast<double>(std::count_if(
                                         a.begin(), a.end(), [&](double x) { return x <= ms; })) /
                                         a.size();
    cdf.push_back({ms, share});
  }
  auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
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
  CheckOption(!bins_m.empty() && std::is_sorted(bins_m.begin(), bins_m.end()), kComponent,
              "bins_m must be ascending");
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
    std::vector<const dataset::EventRecord*> mine;
    for (const auto& e : events) {
      if (e.sequence == id && e.truth) mine.push_back(&e);
    }
    if (!mine.empty()) {
      // Only what scoring needs: the PTS and the masks around each event (not the audio, not
      // every frame's mask).
      s.pts_s = rd.Pts(id);
      for (const dataset::EventRecord* e : mine) {
        TruthEvent t;
        t.sequence = id;
        t.index = e->event;
        t.has_times = true;
        t.t_video_s = e->t_video_s;
        t.t_audio_s = e->t_audio_s;
        t.frame_e = e->frame_e;
        t.frame_s = e->frame_s;
        t.t_frame_e_s = s.pts_s.at(static_cast<size_t>(e->frame_e));
        t.t_frame_s_s = s.pts_s.at(static_cast<size_t>(e->frame_s));
        t.range_m = e->range_m;
        t.material = e->material;
        t.object = e->object;
        t.audible = e->audible;
        t.visible = e->visible;
        t.snr_db = e->snr_db;
        t.bbox = e->bbox;
        // Frames a lower-fps run may name as I_e (30 fps: up to 8 source frames earlier).
        for (auto& [k, m] : rd.Masks(id, e->frame_e - 10, e->frame_s + 2)) {
          cv::Mat m255 = m * 255;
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

ScoreResult Score(const GroundTruth& truth, const std::vector<Prediction>& preds,
                  const ScoreOptions& o) {
  o.Check();
  ScoreResult out;
  out.csv.push_back({"method",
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
                     "rel_err"});
  std::map<std::string, const SequenceTruth*> by_id;
  for (const SequenceTruth& s : truth.sequences) by_id[s.id] = &s;
  // Groups: method × fps × interp.
  std::map<std::tuple<std::string, double, std::string>, std::vector<const Prediction*>> groups;
  std::set<std::string> unknown;
  for (const Prediction& p : preds) {
    if (!by_id.count(p.sequence)) {
      unknown.insert(p.sequence);
      continue;
    }
    groups[{p.method, p.fps, p.interp}].push_back(&p);
  }
  json report = {{"format", "avd-report"},
                 {"version", 1},
                 {"dataset", truth.dataset},
                 {"split", truth.split},
                 {"bins_m", o.bins_m},
                 {"bin_names", BinNames(o.bins_m)},
                 {"sequences", truth.sequences.size()},
                 {"groups", json::array()},
                 {"notes", json::array()}};
  if (!unknown.empty()) {
    report["notes"].push_back(StrCat(
        unknown.size(), " predicted sequence id(s) are not in the split and were ignored, e.g. ",
        *unknown.begin()));
  }
  int n_truth_events = 0, n_audible = 0, n_visible = 0, n_scorable = 0;
  for (const SequenceTruth& s : truth.sequences) {
    for (const TruthEvent& t : s.events) {
      ++n_truth_events;
      n_audible += t.audible;
      n_visible += t.visible;
      n_scorable += t.Scorable();
    }
  }
  const auto bins = BinNames(o.bins_m);
  for (const auto& [key, group] : groups) {
    const auto& [method, fps, interp] = key;
    std::vector<Pair> pairs;
    std::vector<const Prediction*> unmatched;
    std::map<std::string, std::vector<const Prediction*>> per_seq;
    for (const Prediction* p : group) per_seq[p->sequence].push_back(p);
    for (const SequenceTruth& s : truth.sequences) {
      auto it = per_seq.find(s.id);
      std::vector<const Prediction*> ps =
          it == per_seq.end() ? std::vector<const Prediction*>{} : it->second;
      std::vector<bool> used(ps.size(), false);
      // Pair by time where both have times (closest first), else by confidence in order.
      struct Cand {
        double cost;
        size_t p, t;
      };
      std::vector<Cand> cands;
      for (size_t i = 0; i < ps.size(); ++i) {
        for (size_t k = 0; k < s.events.size(); ++k) {
          const TruthEvent& t = s.events[k];
          if (t.has_times && std::isfinite(ps[i]->t_video_s)) {
            const double d = std::abs(ps[i]->t_video_s - t.t_video_s);
            if (d <= o.match_window_s) cands.push_back({d, i, k});
          } else {
            cands.push_back({1e3 - ps[i]->confidence + static_cast<double>(k), i, k});
          }
        }
      }
      std::sort(cands.begin(), cands.end(),
                [](const Cand& a, const Cand& b) { return a.cost < b.cost; });
      std::vector<bool> tused(s.events.size(), false);
      for (const Cand& c : cands) {
        if (used[c.p] || tused[c.t]) continue;
        used[c.p] = true;
        tused[c.t] = true;
        Pair pr;
        pr.p = ps[c.p];
        pr.t = &s.events[c.t];
        pr.s = &s;
        // Found (Table IV): the mask (or box) overlaps and the time lies in the true bracket.
        // The mask is compared with the truth at the frame the prediction names as I_e.
        const auto near = pr.t->masks_near.find(pr.p->frame_e);
        const cv::Mat& tmask = near != pr.t->masks_near.end() ? near->second : pr.t->mask;
        if (!tmask.empty() && !pr.p->mask.empty())
          pr.iou =
              pipeline::MaskIoU(pr.p->mask, tmask);  // a mask of the wrong size overlaps nothing
        else if (pr.t->bbox.area() > 0 && pr.p->bbox.area() > 0)
          pr.iou = BoxIoU(pr.p->bbox, pr.t->bbox);
        if (pr.t->has_times) {
          // A prediction without a time cannot lie in the bracket.
          pr.in_bracket = pr.in_bracket_strict = false;
          if (std::isfinite(pr.p->t_video_s)) {
            const auto [a, b] =
                Bracket(s.pts_s, pr.p->fps, pr.t->t_video_s, pr.t->t_frame_e_s, pr.t->t_frame_s_s);
            const double slack = o.bracket_slack_frac * (b - a);
            pr.in_bracket = pr.p->t_video_s >= a - slack && pr.p->t_video_s <= b + slack;
            pr.in_bracket_strict = pr.p->t_video_s >= a && pr.p->t_video_s <= b;
          }
        }
        // Where the truth has a mask or a box, the prediction must overlap it (no mask and no
        // box overlaps nothing); only truth without either is matched on time alone.
        const bool truth_has_region = !tmask.empty() || pr.t->bbox.area() > 0;
        pr.found = (truth_has_region ? pr.iou > o.iou_min : true) && pr.in_bracket;
        pr.found_strict = pr.found && pr.in_bracket_strict;
        pairs.push_back(pr);
      }
      for (size_t i = 0; i < ps.size(); ++i) {
        if (!used[i]) unmatched.push_back(ps[i]);
      }
    }
    // Depth over every matched scorable (audible and visible) event, found or not (a wrong mask
    // still gives a range).
    std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> by_bin, by_mat;
    std::vector<double> all_p, all_t, inaud_p, inaud_t, verr, aerr;
    int found = 0, found_audible = 0, found_scorable = 0, found_strict = 0,
        found_scorable_strict = 0;
    for (const Pair& pr : pairs) {
      found += pr.found;
      found_audible += pr.found && pr.t->audible;
      found_scorable += pr.found && pr.t->Scorable();
      found_strict += pr.found_strict;
      found_scorable_strict += pr.found_strict && pr.t->Scorable();
      const double d = pr.p->range_m, g = pr.t->range_m;
      if (pr.t->Scorable()) {
        all_p.push_back(d);
        all_t.push_back(g);
        by_bin[Bin(g, o.bins_m)].first.push_back(d);
        by_bin[Bin(g, o.bins_m)].second.push_back(g);
        by_mat[pr.t->material].first.push_back(d);
        by_mat[pr.t->material].second.push_back(g);
        if (pr.t->has_times && std::isfinite(pr.p->t_video_s))
          verr.push_back((pr.p->t_video_s - pr.t->t_video_s) * 1e3);
        if (pr.t->has_times && std::isfinite(pr.p->t_audio_s))
          aerr.push_back((pr.p->t_audio_s - pr.t->t_audio_s) * 1e3);
      } else {
        inaud_p.push_back(d);  // heard too faintly (or seen outside the frames)
        inaud_t.push_back(g);
      }
      out.csv.push_back({method,
                         StrCat(fps),
                         interp,
                         pr.s->id,
                         StrCat(pr.t->index),
                         pr.t->material,
                         Bin(g, o.bins_m),
                         pr.t->audible ? "1" : "0",
                         pr.t->visible ? "1" : "0",
                         "1",
                         pr.found ? "1" : "0",
                         StrCat(pr.iou),
                         pr.t->has_times ? StrCat(pr.t->t_video_s) : "",
                         StrCat(pr.p->t_video_s),
                         pr.t->has_times ? StrCat((pr.p->t_video_s - pr.t->t_video_s) * 1e3) : "",
                         pr.t->has_times ? StrCat(pr.t->t_audio_s) : "",
                         StrCat(pr.p->t_audio_s),
                         pr.t->has_times ? StrCat((pr.p->t_audio_s - pr.t->t_audio_s) * 1e3) : "",
                         StrCat(g),
                         StrCat(d),
                         StrCat(std::abs(d - g)),
                         StrCat(std::abs(d - g) / g)});
    }
    json depth = {{"all", ComputeDepthMetrics(all_p, all_t).ToJson()}};
    for (const std::string& b : bins)
      depth[b] = ComputeDepthMetrics(by_bin[b].first, by_bin[b].second).ToJson();
    json materials = json::object();
    for (const auto& [m, v] : by_mat)
      materials[m] = ComputeDepthMetrics(v.first, v.second).ToJson();
    json missed = json::array();
    std::map<const TruthEvent*, const Pair*> pair_of;
    for (const Pair& x : pairs) pair_of[x.t] = &x;
    for (const SequenceTruth& s : truth.sequences) {
      for (const TruthEvent& t : s.events) {
        const auto found_pair = pair_of.find(&t);
        const Pair* pr = found_pair == pair_of.end() ? nullptr : found_pair->second;
        if (pr && pr->found) continue;
        std::string reason =
            !pr ? "no prediction near it"
            : !pr->in_bracket
                ? (std::isfinite(pr->p->t_video_s) ? "predicted time outside the true frame bracket"
                                                   : "the prediction has no t_video_s")
            : pr->iou < 0 ? "the prediction has no mask or box to compare"
                          : StrCat("mask IoU ", pr->iou, " <= ", o.iou_min);
        missed.push_back({{"sequence", s.id},
                          {"event", t.index},
                          {"range_m", t.range_m},
                          {"material", t.material},
                          {"audible", t.audible},
                          {"visible", t.visible},
                          {"reason", reason}});
        if (!pr) {
          out.csv.push_back({method,
                             StrCat(fps),
                             interp,
                             s.id,
                             StrCat(t.index),
                             t.material,
                             Bin(t.range_m, o.bins_m),
                             t.audible ? "1" : "0",
                             t.visible ? "1" : "0",
                             "0",
                             "0",
                             "",
                             t.has_times ? StrCat(t.t_video_s) : "",
                             "",
                             "",
                             t.has_times ? StrCat(t.t_audio_s) : "",
                             "",
                             "",
                             StrCat(t.range_m),
                             "",
                             "",
                             ""});
        }
      }
    }
    for (const Prediction* p : unmatched) {
      const SequenceTruth* s = by_id.at(p->sequence);
      out.csv.push_back({method,
                         StrCat(fps),
                         interp,
                         p->sequence,
                         "",
                         s->material,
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
                         ""});
    }
    const int n_pred = static_cast<int>(group.size());
    json g = {{"method", method},
              {"fps", fps},
              {"interp", interp},
              {"depth", depth},
              {"depth_inaudible", ComputeDepthMetrics(inaud_p, inaud_t).ToJson()},
              {"materials", materials},
              {"events",
               {{"truth", n_truth_events},
                {"audible", n_audible},
                {"predicted", n_pred},
                {"matched", pairs.size()},
                {"found", found},
                {"found_audible", found_audible},
                {"visible", n_visible},
                {"scorable", n_scorable},
                {"found_scorable", found_scorable},
                {"unmatched_predictions", unmatched.size()},
                {"recall", n_scorable ? json(static_cast<double>(found_scorable) / n_scorable)
                                      : json(nullptr)},
                {"recall_all", n_truth_events ? json(static_cast<double>(found) / n_truth_events)
                                              : json(nullptr)},
                {"precision", n_pred ? json(static_cast<double>(found) / n_pred) : json(nullptr)},
                {"bracket_slack_frac", o.bracket_slack_frac},
                {"recall_strict",
                 n_scorable ? json(static_cast<double>(found_scorable_strict) / n_scorable)
                            : json(nullptr)},
                {"precision_strict",
                 n_pred ? json(static_cast<double>(found_strict) / n_pred) : json(nullptr)}}},
              {"temporal", {{"video_ms", Stats(verr)}, {"audio_ms", Stats(aerr)}}},
              {"missed", missed}};
    report["groups"].push_back(g);
  }
  // The stereo baseline (Table III's ZED SDK row): the ZED's range at each anchor.
  {
    std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> by_bin;
    std::vector<double> all_p, all_t;
    int missing = 0;
    for (const SequenceTruth& s : truth.sequences) {
      const double g = s.events.empty() ? s.range_m : s.events.front().range_m;
      if (!std::isfinite(s.zed_range_m)) {
        ++missing;
        continue;
      }
      all_p.push_back(s.zed_range_m);
      all_t.push_back(g);
      by_bin[Bin(g, o.bins_m)].first.push_back(s.zed_range_m);
      by_bin[Bin(g, o.bins_m)].second.push_back(g);
    }
    if (!all_p.empty()) {
      json depth = {{"all", ComputeDepthMetrics(all_p, all_t).ToJson()}};
      for (const std::string& b : bins)
        depth[b] = ComputeDepthMetrics(by_bin[b].first, by_bin[b].second).ToJson();
      report["groups"].push_back({{"method", "zed"},
                                  {"fps", 0},
                                  {"interp", "stereo"},
                                  {"depth", depth},
                                  {"sequences_without_zed", missing}});
    }
  }
  out.report = std::move(report);
  return out;
}

}  // namespace avd::eval
