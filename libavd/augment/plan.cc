#include "libavd/augment/plan.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>

#include "libavd/core/air.h"
#include "libavd/core/error.h"
#include "libavd/core/splitmix.h"

namespace avd::augment {
using nlohmann::json;
namespace {
constexpr const char* kComponent = "augment.plan";

// The draw stream of one augmented sequence.
class Draws {
 public:
  explicit Draws(uint64_t seed) : state_(seed) {}
  uint64_t Next() { return SplitMix64(&state_); }
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  int Int(int lo, int hi) {                                                   // [lo, hi]
    return lo + static_cast<int>(Next() % static_cast<uint64_t>(hi - lo + 1));
  }
  double In(double lo, double hi) { return lo == hi ? lo : lo + (hi - lo) * Uniform(); }

 private:
  uint64_t state_;
};

int64_t AttrInt(const json& a, const char* key, int64_t fallback) {
  return a.contains(key) && a[key].is_number() ? a[key].get<int64_t>() : fallback;
}

// The times of the sequence's impacts so far (contact, sound).
struct Impact {
  double t_video_s, t_audio_s;
};

// What the sequence holds so far: its impacts, and per frame the boxes of its objects.
struct Scene {
  std::vector<Impact> impacts;
  std::vector<std::vector<cv::Rect2d>> boxes;
};

// Whether `x` keeps gap_s from every impact in `have`; with keep_order, the two sounds also come
// in the order of their contacts.
bool FarFromAll(const std::vector<Impact>& have, const Impact& x, double gap_s, bool keep_order) {
  for (const Impact& h : have) {
    if (std::abs(h.t_video_s - x.t_video_s) < gap_s || std::abs(h.t_audio_s - x.t_audio_s) < gap_s)
      return false;
    if (keep_order && (h.t_video_s < x.t_video_s) != (h.t_audio_s < x.t_audio_s)) return false;
  }
  return true;
}

cv::Rect2d Mapped(const Placement& w, const cv::Rect& r) {
  return {w.Map(cv::Point2d(r.x, r.y)), w.Map(cv::Point2d(r.br().x, r.br().y))};
}

// Whether the object of `s`, placed by `w`, keeps gap_px from every object of the scene in
// every frame both are in (apart across the frame or up and down: the larger of the two gaps
// between their boxes). At -4096 or less, objects may overlap anywhere.
bool ApartInEveryFrame(const SourceSeq& s, const Placement& w, const Scene& sc, double gap_px) {
  if (gap_px <= -4096) return true;
  for (size_t k = 0; k < s.boxes.size(); ++k) {
    const int64_t to = static_cast<int64_t>(k) + w.shift_frames;
    if (s.boxes[k].empty() || to < 0 || to >= static_cast<int64_t>(sc.boxes.size())) continue;
    const cv::Rect2d a = Mapped(w, s.boxes[k]);
    for (const cv::Rect2d& h : sc.boxes[static_cast<size_t>(to)]) {
      const double gx = std::max(a.x, h.x) - std::min(a.br().x, h.br().x);
      const double gy = std::max(a.y, h.y) - std::min(a.br().y, h.br().y);
      if (std::max(gx, gy) < gap_px) return false;
    }
  }
  return true;
}

void Occupy(const SourceSeq& s, const Placement& w, Scene* sc) {
  for (size_t k = 0; k < s.boxes.size(); ++k) {
    const int64_t to = static_cast<int64_t>(k) + w.shift_frames;
    if (s.boxes[k].empty() || to < 0 || to >= static_cast<int64_t>(sc->boxes.size())) continue;
    sc->boxes[static_cast<size_t>(to)].push_back(Mapped(w, s.boxes[k]));
  }
}

// The whole-frame shift nearest `drawn` (within kShiftSearch frames, inside [lo, hi]) under which
// every frame that shows the source's object lands at the source's time plus one constant, to
// `tolerance_s` (frame steps need not be even: 240 fps in 1/600 s ticks alternates 5.00 and
// 3.33 ms). INT_MIN when there is none.
constexpr int kShiftSearch = 8;
int SteadyShift(const SourceSeq& b, const SourceSeq& s, int drawn, int lo, int hi,
                double tolerance_s) {
  const int tb = static_cast<int>(b.pts_s.size());
  for (int k = 0; k <= 2 * kShiftSearch; ++k) {
    const int shift = drawn + (k % 2 == 0 ? k / 2 : -(k + 1) / 2);
    if (shift < lo || shift > hi) continue;
    double least = std::numeric_limits<double>::infinity(), most = -least;
    for (size_t i = 0; i < s.pts_s.size(); ++i) {
      const int to = static_cast<int>(i) + shift;
      if (s.boxes[i].empty() || to < 0 || to >= tb) continue;
      const double d = b.pts_s[static_cast<size_t>(to)] - s.pts_s[i];
      least = std::min(least, d);
      most = std::max(most, d);
    }
    if (most - least <= tolerance_s) return shift;
  }
  return std::numeric_limits<int>::min();
}

// A placement of source `s` into base `b`, or false when the draw does not fit: the contacts
// inside the margins, each contact's box inside the frame, each sound inside the audio, every
// impact min_gap_s from the others and the object min_gap_px from the others in every frame.
bool TryPlace(const SourceSeq& b, const SourceSeq& s, const AugmentOptions& o, Draws& d,
              Scene* scene, PastePlan* p) {
  int lo_fe = 1 << 30, hi_fs = -1;
  for (const auto& e : s.events) {
    lo_fe = std::min(lo_fe, e.frame_e);
    hi_fs = std::max(hi_fs, e.frame_s);
  }
  const int tb = static_cast<int>(b.pts_s.size());
  // The first contact no earlier than lead_in_s into the base (by its PTS) either.
  int lead = 0;
  while (lead < tb && b.pts_s[static_cast<size_t>(lead)] - b.pts_s.front() < o.lead_in_s) ++lead;
  const int lo = std::max(o.margin_frames, lead) - lo_fe, hi = tb - 1 - o.margin_frames - hi_fs;
  if (lo > hi) return false;
  p->where.shift_frames = SteadyShift(b, s, d.Int(lo, hi), lo, hi, o.max_pts_jitter_s);
  if (p->where.shift_frames == std::numeric_limits<int>::min()) return false;
  p->where.offset_px = cv::Point2d(std::round(d.In(o.dx_min_px, o.dx_max_px)),
                                   std::round(d.In(o.dy_min_px, o.dy_max_px)));
  p->where.scale = d.In(o.scale_min, o.scale_max);
  p->range_ratio = 1;
  if (o.rerange) {
    p->range_ratio = std::exp(d.In(std::log(o.rerange_min), std::log(o.rerange_max)));
    p->where.scale /= p->range_ratio;  // farther: smaller, in proportion (pinhole)
  }
  const cv::Rect first = s.events.front().bbox;
  p->where.center_px = cv::Point2d(first.x + first.width / 2.0, first.y + first.height / 2.0);
  p->shift_s.clear();
  p->delay_s.clear();
  std::vector<Impact> mine;
  for (const auto& e : s.events) {
    if (e.bbox.empty()) return false;
    const cv::Point2d tl = p->where.Map(cv::Point2d(e.bbox.x, e.bbox.y));
    const cv::Point2d br = p->where.Map(cv::Point2d(e.bbox.br().x, e.bbox.br().y));
    if (tl.x < 1 || tl.y < 1 || br.x > b.width - 1 || br.y > b.height - 1) return false;
    const int to = e.frame_e + p->where.shift_frames;  // inside [margin, T - 1 - margin]
    const double shift = b.pts_s[static_cast<size_t>(to)] - s.pts_s[static_cast<size_t>(e.frame_e)];
    // Moved to k × its range: heard (k − 1)·r/v later; through the base's air (--base-air):
    // k·r/v_base after its contact instead of r/v_source.
    double delay = (p->range_ratio - 1) * e.range_m / SpeedOfSound(e.temperature_c);
    if (o.base_air) {
      const double t_base = b.attrs.value("temperature_c", e.temperature_c);
      delay += p->range_ratio * e.range_m *
               (1 / SpeedOfSound(t_base) - 1 / SpeedOfSound(e.temperature_c));
    }
    const Impact x{e.t_video_s + shift, e.t_audio_s + shift + delay};
    const double at = (x.t_audio_s - b.audio_t0_s) * b.audio_rate;
    if (at < o.FadeIn(e.truth) * b.audio_rate + 1 ||
        at > static_cast<double>(b.audio_samples) - o.min_sound_s * b.audio_rate)
      return false;
    if (!FarFromAll(scene->impacts, x, o.min_gap_s, o.keep_order) ||
        !FarFromAll(mine, x, o.min_gap_s, false))
      return false;
    mine.push_back(x);
    p->shift_s.push_back(shift);
    p->delay_s.push_back(delay);
  }
  if (!ApartInEveryFrame(s, p->where, *scene, o.min_gap_px)) return false;
  scene->impacts.insert(scene->impacts.end(), mine.begin(), mine.end());
  Occupy(s, p->where, scene);
  return true;
}

uint64_t SeedOf(uint64_t seed, const std::string& split, int index) {
  const uint64_t code = split == "train" ? 1 : split == "val" ? 2 : 3;
  uint64_t s = SplitMix64Of(seed);
  s = SplitMix64Of(s ^ code);
  return SplitMix64Of(s ^ static_cast<uint64_t>(index));
}

// Tries to fill one base with sources up to `want` events.
bool FillBase(const SourceSplit& sp, const AugmentOptions& o, int want, Draws& d,
              SequencePlan* plan) {
  const SourceSeq& b = sp.seqs[plan->base];
  Scene scene;
  for (const auto& e : b.events) scene.impacts.push_back({e.t_video_s, e.t_audio_s});
  scene.boxes.resize(b.pts_s.size());
  Occupy(b, Placement{}, &scene);
  plan->events = static_cast<int>(b.events.size());
  plan->pastes.clear();
  std::vector<size_t> used = {plan->base};
  for (int attempt = 0; attempt < 64 && plan->events < want; ++attempt) {
    const size_t si = static_cast<size_t>(d.Int(0, static_cast<int>(sp.seqs.size()) - 1));
    const SourceSeq& s = sp.seqs[si];
    if (std::find(used.begin(), used.end(), si) != used.end()) continue;
    if (plan->events + static_cast<int>(s.events.size()) > o.events_max) continue;
    if (s.width != b.width || s.height != b.height || s.audio_rate != b.audio_rate) continue;
    PastePlan p;
    p.source = si;
    if (!TryPlace(b, s, o, d, &scene, &p)) continue;
    used.push_back(si);
    plan->pastes.push_back(p);
    plan->events += static_cast<int>(s.events.size());
  }
  return plan->events >= o.events_min && plan->events <= o.events_max;
}
}  // namespace

SourceSplit LoadSourceSplit(const std::filesystem::path& dataset, const std::string& split) {
  SourceSplit sp;
  sp.name = split;
  sp.reader = std::make_unique<dataset::SplitReader>(dataset, split);
  std::map<std::string, std::vector<dataset::EventRecord>> by_seq, estimated;
  for (auto& e : sp.reader->Events()) (e.truth ? by_seq : estimated)[e.sequence].push_back(e);
  for (const std::string& id : sp.reader->ids()) {
    SourceSeq q;
    q.id = id;
    q.attrs = sp.reader->Attrs(id);
    // A real recording's object and collisions as the build's labeller found them (its masks
    // and estimated times, docs/dataset.md): cut and pasted as truth would be.
    const std::string mask_source = q.attrs.value("mask_source", "");
    if (!by_seq.count(id) && mask_source != "" && mask_source != "truth" && estimated.count(id))
      by_seq[id] = estimated[id];
    if (q.attrs.value("store", "") == "delta") {
      throw Error(kComponent, StrCat(sp.reader->path().string(), ": sequence ", id,
                                     " is itself augmented: augment from a dataset of "
                                     "avd-build (raw sequences)"));
    }
    if (AttrInt(q.attrs, "has_masks", 0) != 1) {
      ++sp.without_masks;
      continue;
    }
    auto it = by_seq.find(id);
    if (it == by_seq.end()) {
      ++sp.without_events;
      continue;
    }
    q.events = it->second;
    std::sort(q.events.begin(), q.events.end(),
              [](const auto& x, const auto& y) { return x.t_audio_s < y.t_audio_s; });
    q.pts_s = sp.reader->Pts(id);
    q.boxes.assign(q.pts_s.size(), cv::Rect());
    for (const auto& [k, m] : sp.reader->Masks(id, 0, static_cast<int>(q.pts_s.size()) - 1)) {
      if (k >= 0 && static_cast<size_t>(k) < q.boxes.size())
        q.boxes[static_cast<size_t>(k)] = cv::boundingRect(m);
    }
    q.width = static_cast<int>(AttrInt(q.attrs, "width", 0));
    q.height = static_cast<int>(AttrInt(q.attrs, "height", 0));
    q.audio_rate = static_cast<int>(AttrInt(q.attrs, "audio_rate", 0));
    q.audio_samples = AttrInt(q.attrs, "audio_samples", 0);
    q.audio_t0_s = q.attrs.value("audio_t0_s", 0.0);
    sp.seqs.push_back(std::move(q));
  }
  return sp;
}

SequencePlan PlanSequence(const SourceSplit& sp, int index, const AugmentOptions& o) {
  SequencePlan plan;
  plan.split = sp.name;
  plan.index = index;
  char id[64];
  std::snprintf(id, sizeof(id), "aug.%s.%06d", sp.name.c_str(), index);
  plan.id = id;
  plan.seed = SeedOf(o.seed, sp.name, index);
  Draws d(plan.seed);
  if (sp.seqs.size() < 2) {
    throw Error(kComponent, StrCat("split ", sp.name, ": ", sp.seqs.size(),
                                   " usable sequence(s) (with masks and truth events); a paste "
                                   "needs a base and a source from the same split"));
  }
  for (int tries = 0; tries < 200; ++tries) {
    const int want = d.Int(o.events_min, o.events_max);
    plan.base = static_cast<size_t>(d.Int(0, static_cast<int>(sp.seqs.size()) - 1));
    if (static_cast<int>(sp.seqs[plan.base].events.size()) >= want) continue;
    if (FillBase(sp, o, want, d, &plan)) return plan;
  }
  throw Error(kComponent,
              StrCat("split ", sp.name, ": could not make ", plan.id, " with ", o.events_min, "-",
                     o.events_max,
                     " events in 200 tries (sources do not fit the bases' frames "
                     "and margins, or their impacts crowd each other: try fewer events, a "
                     "smaller margin_frames, lead_in_s or min_gap_s)"));
}

json SequencePlan::Draws(const SourceSplit& sp) const {
  json list = json::array();
  for (const PastePlan& p : pastes) {
    list.push_back({{"source", sp.seqs[p.source].id},
                    {"shift_frames", p.where.shift_frames},
                    {"dx_px", p.where.offset_px.x},
                    {"dy_px", p.where.offset_px.y},
                    {"scale", p.where.scale},
                    {"center_px", {p.where.center_px.x, p.where.center_px.y}},
                    {"shift_s", p.shift_s},
                    {"range_ratio", p.range_ratio},
                    {"delay_s", p.delay_s}});
  }
  return {{"seed", seed}, {"base", sp.seqs[base].id}, {"pastes", list}};
}

std::vector<int> SplitCounts(const std::vector<const SourceSplit*>& splits, int count) {
  size_t total = 0;
  for (const SourceSplit* s : splits) total += s->seqs.size();
  std::vector<int> out(splits.size(), 0);
  if (total == 0) return out;
  std::vector<std::pair<double, size_t>> rest;
  int given = 0;
  for (size_t i = 0; i < splits.size(); ++i) {
    const double share = static_cast<double>(count) * splits[i]->seqs.size() / total;
    out[i] = static_cast<int>(std::floor(share));
    given += out[i];
    rest.emplace_back(share - out[i], i);
  }
  std::stable_sort(rest.begin(), rest.end(), [](auto& x, auto& y) { return x.first > y.first; });
  for (size_t k = 0; given < count; ++k, ++given) ++out[rest[k % rest.size()].second];
  return out;
}

}  // namespace avd::augment
