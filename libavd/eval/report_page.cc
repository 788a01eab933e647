#include "libavd/eval/report_page.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <set>
#include <sstream>

#include "libavd/core/error.h"
#include "libavd/core/format.h"
#include "libavd/core/parallel.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/reader.h"
#include "libavd/eval/report.h"
#include "libavd/eval/report_rows.h"
#include "libavd/eval/svg_plot.h"

namespace avd::eval {
namespace fs = std::filesystem;
using nlohmann::json;
namespace {
constexpr const char* kComponent = "eval.page";

const json* GroupOf(const json& report, const std::string& method, double fps,
                    const std::string& interp) {
  for (const json& g : report["groups"]) {
    if (g.value("method", "") == method && g.value("interp", "") == interp &&
        std::abs(g.value("fps", 0.0) - fps) < 1e-9)
      return &g;
  }
  return nullptr;
}

std::string Safe(const std::string& s) {
  std::string o;
  for (char c : s)
    o += std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' ? c : '_';
  return o;
}

}  // namespace

void PageOptions::Check() const {
  if (strips && dataset.empty())
    throw Error(kComponent, "strips need the dataset", ErrorKind::kUsage);
  if (strip_frames < 1 || strip_frames > 32)
    throw Error(kComponent, StrCat("strip frames must lie in [1, 32], not ", strip_frames),
                ErrorKind::kUsage);
}

std::vector<std::string> StripNames(const ScoreResult& res) {
  const EventRows rows(res.csv);
  std::vector<std::string> names(rows.size());
  std::map<std::string, int> fp;
  for (size_t r = 1; r < rows.size(); ++r) {
    const std::string& seq = rows.At(r, "sequence");
    const std::string& ev = rows.At(r, "event");
    names[r] = ev.empty() ? StrCat(Safe(seq), "_fp", ++fp[seq]) : StrCat(Safe(seq), "_", ev);
  }
  return names;
}

json WriteStrip(const fs::path& png, const StripInput& input) {
  cv::Mat img;
  json meta = RenderStrip(input, &img);
  WriteFileAtomic(png, EncodePng(img));
  meta["title"] = input.title;
  meta["lines"] = input.lines;
  return meta;
}

namespace {
// One strip to draw: its name, the events.csv row whose numbers it shows, the truth event (or
// none: an unmatched prediction) and the prediction.
struct StripJob {
  std::string name;
  size_t row = 0;
  const dataset::EventRecord* truth = nullptr;
  const Prediction* pred = nullptr;
};

// The prediction of an events.csv row: same sequence, run and T̂_video.
const Prediction* FindPrediction(const EventRows& rows, size_t r,
                                 const std::multimap<std::string, const Prediction*>& by_seq) {
  const double t = rows.Num(r, "t_video_pred_s");
  if (!std::isfinite(t)) return nullptr;
  const Prediction* best = nullptr;
  const auto [lo, hi] = by_seq.equal_range(rows.At(r, "sequence"));
  for (auto it = lo; it != hi; ++it) {
    const Prediction* p = it->second;
    if (p->method != rows.At(r, "method") || p->interp != rows.At(r, "interp") ||
        std::abs(p->fps - rows.Num(r, "fps")) > 1e-6)
      continue;
    if (!best || std::abs(p->t_video_s - t) < std::abs(best->t_video_s - t)) best = p;
  }
  return best && std::abs(best->t_video_s - t) < 1e-6 ? best : nullptr;
}

std::string MissedReason(const json* group, const std::string& seq, int event) {
  if (!group) return "";
  for (const json& m : (*group)["missed"]) {
    if (m.value("sequence", "") == seq && m.value("event", -1) == event)
      return m.value("reason", "");
  }
  return "";
}

// Why an unmatched prediction found no truth event: the nearest one in its sequence.
std::string UnmatchedReason(const Prediction& p,
                            const std::vector<const dataset::EventRecord*>& events) {
  const dataset::EventRecord* near = nullptr;
  for (const dataset::EventRecord* e : events) {
    if (!near || std::abs(e->t_video_s - p.t_video_s) < std::abs(near->t_video_s - p.t_video_s))
      near = e;
  }
  if (!near) return "unmatched prediction: the sequence has no truth event";
  const double dt_ms = (p.t_video_s - near->t_video_s) * 1e3;
  return StrCat("unmatched prediction: nearest truth event #", near->event, " at ",
                Fixed(dt_ms, 1, true), " ms",
                std::abs(dt_ms) > 50 ? " (outside the 50 ms match window)"
                                     : " (paired with another prediction, or too little overlap)");
}

struct SeqData {
  std::vector<double> pts;
};

// The frames k before I_e and k after I_s (I_s = I_e + 1 when unknown), with the object's mask
// in each (`label` in the dataset's masks; a prediction's own mask at I_e for an unmatched one).
void AddFrames(const dataset::SplitReader& rd, const std::string& id, const SeqData& sd, int fe,
               int fs, int k, int label, const Prediction* own, StripInput* in) {
  const int n = static_cast<int>(sd.pts.size());
  if (n == 0 || fe < 0) return;
  fe = std::min(fe, n - 1);
  fs = fs > fe ? std::min(fs, n - 1) : std::min(fe + 1, n - 1);
  const int first = std::max(0, fe - k + 1), last = std::min(n - 1, fs + k - 1);
  const std::map<int, cv::Mat> frames = rd.Frames(id, first, last);
  const std::map<int, cv::Mat> masks =
      label > 0 ? rd.Masks(id, first, last) : std::map<int, cv::Mat>{};
  for (int i = first; i <= last; ++i) {
    const auto f = frames.find(i);
    if (f == frames.end()) continue;
    if (i == fe) in->contact_e = static_cast<int>(in->frames_rgb.size());
    if (i == fs) in->contact_s = static_cast<int>(in->frames_rgb.size());
    in->frames_rgb.push_back(f->second);
    in->frame_t_s.push_back(sd.pts[size_t(i)]);
    in->frame_index.push_back(i);
    cv::Mat m;
    const auto mk = masks.find(i);
    if (mk != masks.end()) m = mk->second == label;
    if (own && i == fe && !own->mask.empty() && own->mask.size() == f->second.size()) m = own->mask;
    in->masks.push_back(m);
    if (!m.empty()) {
      const cv::Moments mo = cv::moments(m, true);
      if (mo.m00 > 0)
        in->centroids.push_back({sd.pts[size_t(i)], mo.m10 / mo.m00, mo.m01 / mo.m00});
    }
  }
}

// Only the audio the strip's axis can show, read from the dataset as the chunks that hold it.
void AudioWindow(const dataset::SplitReader& rd, const std::string& id, StripInput* in) {
  const auto [lo, hi] = StripAudioSpan(*in);
  if (lo > hi) return;
  dataset::SplitReader::AudioSpan a = rd.Audio(id, lo, hi);
  in->audio = std::move(a.samples);
  in->audio_t0_s = a.t0_s;
  in->audio_rate = a.rate;
}

StripInput BuildStrip(const StripJob& j, const EventRows& rows, const json* lead_group,
                      const dataset::SplitReader& rd, const SeqData& sd,
                      const std::vector<const dataset::EventRecord*>& seq_events, int k) {
  StripInput in;
  const size_t r = j.row;
  const std::string& seq = rows.At(r, "sequence");
  const std::string run =
      StrCat(rows.At(r, "method"), " ", rows.At(r, "fps"), " fps ", rows.At(r, "interp"));
  if (j.truth) {
    const dataset::EventRecord& e = *j.truth;
    in.title = StrCat(seq, "  event ", e.event, "  ", e.material, "  ", rows.At(r, "bin"));
    AddFrames(rd, seq, sd, e.frame_e, e.frame_s, k, e.mask_label, nullptr, &in);
    if (e.truth) {
      in.marks.push_back({MarkKind::kVideoTrue, e.t_video_s});
      in.marks.push_back({MarkKind::kAudioTrue, e.t_audio_s});
    }
    in.t_split_s = e.truth ? e.t_video_s : rows.Num(r, "t_video_pred_s");
    const bool found = rows.At(r, "found") == "1", matched = rows.At(r, "matched") == "1";
    std::string status = found     ? "found"
                         : matched ? StrCat("matched, not found (IoU ", rows.At(r, "iou"), ")")
                                   : "missed";
    const std::string why = found ? "" : MissedReason(lead_group, seq, e.event);
    in.lines.push_back(StrCat(run, ": ", status, why.empty() ? "" : ": " + why,
                              e.audible ? "" : " (inaudible)", e.visible ? "" : " (out of view)"));
  } else {
    in.title = StrCat(seq, "  unmatched prediction  ", rows.At(r, "material"));
    if (j.pred) {
      AddFrames(rd, seq, sd, j.pred->frame_e, j.pred->frame_s, k, 0, j.pred, &in);
      in.lines.push_back(StrCat(run, ": ", UnmatchedReason(*j.pred, seq_events)));
    } else {
      in.lines.push_back(StrCat(run, ": unmatched prediction"));
    }
    in.t_split_s = rows.Num(r, "t_video_pred_s");
  }
  const double tv = rows.Num(r, "t_video_pred_s"), ta = rows.Num(r, "t_audio_pred_s");
  if (std::isfinite(tv)) in.marks.push_back({MarkKind::kVideoPred, tv});
  if (std::isfinite(ta)) in.marks.push_back({MarkKind::kAudioPred, ta});
  if (std::isfinite(tv) && j.pred && std::isfinite(j.pred->t_hw_s))
    in.marks.push_back({MarkKind::kOffset, tv + j.pred->t_hw_s});
  std::string range =
      StrCat("range: true ", rows.At(r, "range_true_m").empty()
                                 ? "-"
                                 : StrCat(Fixed(rows.Num(r, "range_true_m"), 2), " m"));
  if (std::isfinite(rows.Num(r, "range_pred_m"))) {
    range += StrCat(", predicted ", StrCat(Fixed(rows.Num(r, "range_pred_m"), 2), " m"));
    if (std::isfinite(rows.Num(r, "abs_err_m")))
      range += StrCat(", |error| ", StrCat(Fixed(rows.Num(r, "abs_err_m"), 3), " m"), " (",
                      StrCat(Fixed(100 * rows.Num(r, "rel_err"), 1), " %"), ")");
  }
  if (std::isfinite(rows.Num(r, "video_err_ms")))
    range +=
        StrCat("   T_video error ", StrCat(Fixed(rows.Num(r, "video_err_ms"), 3, true), " ms"));
  if (std::isfinite(rows.Num(r, "audio_err_ms")))
    range +=
        StrCat("   T_audio error ", StrCat(Fixed(rows.Num(r, "audio_err_ms"), 3, true), " ms"));
  if (j.pred && std::isfinite(j.pred->t_hw_s))
    range += StrCat("   t_hw ", StrCat(Fixed(j.pred->t_hw_s * 1e3, 3), " ms"));
  in.lines.push_back(range);
  AudioWindow(rd, seq, &in);
  return in;
}

// Draws every strip into dir/events, a sequence's strips at once on the pool.
int DrawStrips(const fs::path& dir, const ScoreResult& res, const EventRows& rows,
               const std::vector<std::string>& names, const std::vector<Prediction>* preds,
               const PageOptions& o) {
  const LeadRun lead = LeadRunOf(res.report);
  const json* lead_group = GroupOf(res.report, lead.method, lead.top, lead.interp);
  const dataset::SplitReader rd(o.dataset, o.split);
  const std::vector<dataset::EventRecord> events = rd.Events();
  std::map<std::pair<std::string, int>, const dataset::EventRecord*> event_of;
  std::map<std::string, std::vector<const dataset::EventRecord*>> events_of;
  for (const dataset::EventRecord& e : events) {
    event_of[{e.sequence, e.event}] = &e;
    events_of[e.sequence].push_back(&e);
  }
  std::multimap<std::string, const Prediction*> by_seq;
  if (preds) {
    for (const Prediction& p : *preds) by_seq.emplace(p.sequence, &p);
  }
  // One job per strip name: a truth event's from its lead row (else its first), in row order.
  std::map<std::string, StripJob> jobs;
  for (size_t r = 1; r < rows.size(); ++r) {
    StripJob& j = jobs[names[r]];
    if (!j.name.empty() && !(lead.Is(rows, r) && !lead.Is(rows, j.row))) continue;
    j.name = names[r];
    j.row = r;
    const std::string& ev = rows.At(r, "event");
    if (!ev.empty()) {
      const auto it = event_of.find({rows.At(r, "sequence"), std::atoi(ev.c_str())});
      j.truth = it == event_of.end() ? nullptr : it->second;
    }
    j.pred = FindPrediction(rows, r, by_seq);
  }
  std::map<std::string, std::vector<const StripJob*>> per_seq;
  for (const auto& [name, j] : jobs) per_seq[rows.At(j.row, "sequence")].push_back(&j);
  std::vector<std::pair<std::string, std::vector<const StripJob*>>> work(per_seq.begin(),
                                                                         per_seq.end());
  fs::create_directories(dir / "events");
  ParallelOptions po;
  po.jobs = o.jobs;
  ParallelFor(work.size(), po, [&](size_t i) {
    const std::string& id = work[i].first;
    SeqData sd;
    sd.pts = rd.Pts(id);  // the audio: each strip its window (AudioWindow)
    const auto ev = events_of.find(id);
    const std::vector<const dataset::EventRecord*> none;
    for (const StripJob* j : work[i].second) {
      const StripInput in = BuildStrip(*j, rows, lead_group, rd, sd,
                                       ev == events_of.end() ? none : ev->second, o.strip_frames);
      json meta = WriteStrip(dir / "events" / (j->name + ".png"), in);
      meta["name"] = j->name;
      meta["sequence"] = id;
      json row = json::object();
      for (size_t c = 0; c < rows.Header().size(); ++c)
        row[rows.Header()[c]] = c < rows.Row(j->row).size() ? rows.Row(j->row)[c] : "";
      meta["row"] = row;
      WriteFileAtomic(dir / "events" / (j->name + ".json"), meta.dump(1) + "\n");
    }
  });
  return static_cast<int>(jobs.size());
}
}  // namespace

StripInput ClipEventStrip(const pipeline::Sequence& seq, const pipeline::Event& e, int k,
                          const std::string& title) {
  StripInput in;
  in.title = title;
  const int n = static_cast<int>(seq.frames.size());
  const int fe = std::clamp(e.frame_e, 0, std::max(0, n - 1));
  const int fs = e.frame_s > fe ? std::min(e.frame_s, n - 1) : std::min(fe + 1, n - 1);
  for (int i = std::max(0, fe - k + 1); i <= std::min(n - 1, fs + k - 1); ++i) {
    if (i == fe) in.contact_e = static_cast<int>(in.frames_rgb.size());
    if (i == fs) in.contact_s = static_cast<int>(in.frames_rgb.size());
    cv::Mat rgb;
    cv::cvtColor(seq.frames[size_t(i)], rgb, cv::COLOR_BGR2RGB);  // LoadClip's frames are BGR
    in.frames_rgb.push_back(rgb);
    in.frame_t_s.push_back(seq.pts_s[size_t(i)]);
    in.frame_index.push_back(i);
    in.masks.push_back(i == fe && e.mask.size() == seq.frames[size_t(i)].size() ? e.mask
                                                                                : cv::Mat());
  }
  in.t_split_s = e.t_video_s;
  in.marks = {{MarkKind::kVideoPred, e.t_video_s},
              {MarkKind::kAudioPred, e.t_audio_s},
              {MarkKind::kOffset, e.t_video_s + e.t_hw_s}};
  // Only the samples the axis shows (a long recording's whole track is not copied per event).
  const auto [lo, hi] = StripAudioSpan(in);
  const auto at = [&](double t) {
    return std::clamp<int64_t>(std::llround((t - seq.audio_t0_s) * seq.audio_rate), 0,
                               static_cast<int64_t>(seq.audio.size()));
  };
  const int64_t a = at(lo), b = std::max(a, at(hi));
  in.audio.assign(seq.audio.begin() + a, seq.audio.begin() + b);
  in.audio_rate = seq.audio_rate;
  in.audio_t0_s = seq.audio_t0_s + static_cast<double>(a) / seq.audio_rate;
  in.lines = {StrCat("range ", StrCat(Fixed(e.range_m, 2), " m"), "   confidence ",
                     Fixed(e.confidence, 2), "   t_hw ", StrCat(Fixed(e.t_hw_s * 1e3, 3), " ms"),
                     "   frames ", e.frame_e, "/", e.frame_s)};
  return in;
}

int WriteReportPage(const fs::path& dir, const ScoreResult& res,
                    const std::vector<Prediction>* preds, const PageOptions& o) {
  o.Check();
  const EventRows rows(res.csv);
  const std::vector<std::string> names = StripNames(res);
  int drawn = 0;
  if (o.strips && rows.size() > 1) drawn = DrawStrips(dir, res, rows, names, preds, o);
  WriteFileAtomic(dir / "index.html",
                  ReportHtml(res.report, res.csv, names, o.strips && drawn > 0));
  return drawn;
}

}  // namespace avd::eval
