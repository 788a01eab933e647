// Frame level (paper §IV-B): the object tracked at full fps around a visual candidate, and the
// frames I_e / I_s that bracket its contact.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"
#include "libavd/pipeline/contact.h"
#include "libavd/pipeline/motion_fit.h"

namespace avd::pipeline {
using fit::FitLine;
using fit::Line;
using fit::Meet;
using fit::ParabolaResidual;
using fit::SquaredResidual;

void FrameLevelOptions::Check() const {
  CheckOption(search_s > 0 && fit_frames >= 2 && gate_frac > 0, "pipeline.frame",
              "bad frame-level options");
  CheckOption(matched_heights_max_interval_s >= 0, "pipeline.frame",
              "matched_heights_max_interval_s must be >= 0");
}

FrameLocalizer::FrameLocalizer(const FrameLevelOptions& options) : o_(options) { o_.Check(); }

namespace {
constexpr double kNot = std::numeric_limits<double>::quiet_NaN();

struct Obs {
  int frame = 0;
  Blob blob;
  cv::Mat mask;
};

// The blob of frame i nearest `near` within `gate` px and of a similar size (a fragment or a
// speck next to the object would jump the track), else the nearest; false when none is.
bool Observe(const Sequence& seq, const Foreground& fg, int min_area_px, double gate, int i,
             const cv::Point2d& near, int near_area, Obs* o) {
  cv::Mat labels;
  const cv::Mat m = fg.Mask(seq.frames[static_cast<size_t>(i)], i);
  const std::vector<Blob> blobs = Blobs(m, min_area_px, &labels);
  int best = -1;
  for (int pass = 0; pass < 2 && best < 0; ++pass) {
    double bd = gate;
    for (size_t b = 0; b < blobs.size(); ++b) {
      if (pass == 0 && near_area > 0 && 3 * blobs[b].area < near_area) continue;
      const double d = cv::norm(blobs[b].centroid - near);
      if (d < bd) {
        bd = d;
        best = static_cast<int>(b);
      }
    }
  }
  if (best < 0) return false;
  o->frame = i;
  o->blob = blobs[static_cast<size_t>(best)];
  cv::compare(labels, o->blob.label, o->mask, cv::CMP_EQ);
  return true;
}

// The object tracked outwards from the candidate frame, nearest blob to nearest blob, over
// `search_s` each way. A frame where only a fragment was found (the object lost in the
// background for a frame) is a gap, not a sample. False when the candidate frame has no blob.
bool Track(const Sequence& seq, const Foreground& fg, const VisualCandidate& c,
           const FrameLevelOptions& o, TrackedObject* tr) {
  const int n = static_cast<int>(seq.frames.size());
  const double search = std::max(o.search_s, 3.5 * seq.FrameInterval());
  const double gate = std::max(o.gate_frac * seq.frames[0].rows, 12.0);
  auto observe = [&](int i, const Obs& last, Obs* out) {
    return Observe(seq, fg, o.min_area_px, gate, i, last.blob.centroid, last.blob.area, out);
  };
  Obs start;
  if (!Observe(seq, fg, o.min_area_px, gate, c.frame, c.centroid, 0, &start)) return false;
  std::vector<Obs> fwd{start}, bwd;
  for (int i = c.frame + 1; i < n && seq.pts_s[static_cast<size_t>(i)] <= c.t_s + search; ++i) {
    Obs ob;
    if (!observe(i, fwd.back(), &ob)) break;
    fwd.push_back(ob);
  }
  for (int i = c.frame - 1; i >= 0 && seq.pts_s[static_cast<size_t>(i)] >= c.t_s - search; --i) {
    Obs ob;
    if (!observe(i, bwd.empty() ? start : bwd.back(), &ob)) break;
    bwd.push_back(ob);
  }
  std::vector<Obs> all(bwd.rbegin(), bwd.rend());
  all.insert(all.end(), fwd.begin(), fwd.end());
  std::vector<int> areas;
  areas.reserve(all.size());
  for (const Obs& ob : all) areas.push_back(ob.blob.area);
  const int median_area = UpperMedian(areas);
  for (const Obs& ob : all) {
    if (3 * ob.blob.area < median_area) continue;
    tr->frames.push_back(ob.frame);
    tr->t_s.push_back(seq.pts_s[static_cast<size_t>(ob.frame)]);
    tr->centroid.push_back(ob.blob.centroid);
    tr->box.push_back(ob.blob.box);
    tr->mask.push_back(ob.mask);
  }
  return true;
}

// Where the parabola through (-1, a), (0, b), (1, c) has its extremum, in (-0.5, 0.5).
double Vertex(double a, double b, double c) {
  const double den = a - 2 * b + c;
  return std::abs(den) < 1e-12 ? 0.0 : std::clamp(0.5 * (a - c) / den, -0.5, 0.5);
}

// The vertical displacement of the object from sample k-1 to sample k: its pixels at k-1 (the
// mask's, grey) matched in frame k, searched within kSearchPx of the centroids' step, to a
// tenth of a pixel by a parabola through the best match and its neighbours. NaN when the object
// is not wholly inside both frames.
constexpr int kSearchPx = 4;
double MatchedStep(const Sequence& seq, const TrackedObject& tr, size_t k) {
  const cv::Rect whole(0, 0, seq.frames[0].cols, seq.frames[0].rows);
  const cv::Point d(static_cast<int>(std::lround(tr.centroid[k].x - tr.centroid[k - 1].x)),
                    static_cast<int>(std::lround(tr.centroid[k].y - tr.centroid[k - 1].y)));
  const cv::Rect& b = tr.box[k - 1];
  const cv::Rect search(b.x + d.x - kSearchPx, b.y + d.y - kSearchPx, b.width + 2 * kSearchPx,
                        b.height + 2 * kSearchPx);
  if ((b & whole) != b || (search & whole) != search || b.area() < 16) return kNot;
  cv::Mat templ, img, score;
  cv::cvtColor(seq.frames[static_cast<size_t>(tr.frames[k - 1])](b), templ, cv::COLOR_RGB2GRAY);
  cv::cvtColor(seq.frames[static_cast<size_t>(tr.frames[k])](search), img, cv::COLOR_RGB2GRAY);
  cv::matchTemplate(img, templ, score, cv::TM_SQDIFF, tr.mask[k - 1](b));
  cv::Point at;
  cv::minMaxLoc(score, nullptr, nullptr, &at, nullptr);
  if (at.y < 1 || at.y + 1 >= score.rows) return kNot;  // at the search's edge: not a match
  const double sub = Vertex(score.at<float>(at.y - 1, at.x), score.at<float>(at.y, at.x),
                            score.at<float>(at.y + 1, at.x));
  return d.y + (at.y - kSearchPx) + sub;
}

// TrackedObject::matched_y, chained from the first sample (a step without a match is the
// centroids').
void MatchedHeights(const Sequence& seq, TrackedObject* tr) {
  if (tr->frames.empty()) return;
  tr->matched_y.assign(1, tr->centroid[0].y);
  for (size_t k = 1; k < tr->frames.size(); ++k) {
    const double step = MatchedStep(seq, *tr, k);
    tr->matched_y.push_back(
        tr->matched_y.back() +
        (std::isfinite(step) ? step : tr->centroid[k].y - tr->centroid[k - 1].y));
  }
}
}  // namespace

std::vector<std::pair<int, cv::Point2d>> FollowTrack(const Sequence& seq, const Foreground& fg,
                                                     const FrameLevelOptions& o,
                                                     const TrackedObject& track, int to_frame) {
  std::vector<std::pair<int, cv::Point2d>> out;
  if (track.frames.empty()) return out;
  const double gate = std::max(o.gate_frac * seq.frames[0].rows, 12.0);
  Obs last;
  last.blob.centroid = track.centroid.back();
  last.blob.area = track.box.back().area() / 2;  // the box over-counts a round mask's pixels
  const int n = std::min(to_frame + 1, static_cast<int>(seq.frames.size()));
  for (int i = track.frames.back() + 1; i < n; ++i) {
    Obs ob;
    if (!Observe(seq, fg, o.min_area_px, gate, i, last.blob.centroid, last.blob.area, &ob)) break;
    out.emplace_back(i, ob.blob.centroid);
    last = ob;
  }
  return out;
}

namespace {
// The track's height at sample k: by matching where it was computed, else the centroid's.
double Height(const TrackedObject& tr, size_t k) {
  return tr.matched_y.empty() ? tr.centroid[k].y : tr.matched_y[k];
}

// The track's y over samples [from, to] (clamped to the track).
void Samples(const TrackedObject& tr, size_t from, size_t to, std::vector<double>* t,
             std::vector<double>* y) {
  for (size_t k = from; k <= to && k < tr.frames.size(); ++k) {
    t->push_back(tr.t_s[k]);
    y->push_back(Height(tr, k));
  }
}

// A collision is a kink: over a longer span (kink_frames a side), two parabolas (one per side)
// fit far better than one smooth parabola through both (a swaying branch turns smoothly;
// gravity bends a flight smoothly). One's residual, and two's plus the noise.
struct Kink {
  double one = 0, two = 0;
  double Ratio() const { return one / two; }
};
Kink KinkAt(const TrackedObject& tr, size_t j, int kink_frames) {
  const size_t mk = static_cast<size_t>(kink_frames);
  std::vector<double> ka, kya, kb, kyb;
  Samples(tr, j + 1 >= mk ? j + 1 - mk : 0, j, &ka, &kya);
  Samples(tr, j + 1, std::min(tr.frames.size() - 1, j + mk), &kb, &kyb);
  const double two = (ka.size() >= 3 ? ParabolaResidual(ka, kya, tr.t_s[j]) : 0.0) +
                     (kb.size() >= 3 ? ParabolaResidual(kb, kyb, tr.t_s[j]) : 0.0);
  ka.insert(ka.end(), kb.begin(), kb.end());
  kya.insert(kya.end(), kyb.begin(), kyb.end());
  const double one = ParabolaResidual(ka, kya, tr.t_s[j]);
  const double noise = 0.3 * 0.3 * static_cast<double>(ka.size());  // centroid noise, px²
  return {one, two + noise};
}

// Whether samples j and j+1 may bracket the contact, and the straightness of their two sides
// (the squared residual of the m-sample lines before and after); NaN when they may not.
// `kink` is raised to this split's kink ratio where it gets that far.
double SplitCost(const TrackedObject& tr, size_t j, int m, const VisualCandidate& c,
                 const FrameLevelOptions& o, double* kink) {
  if (tr.frames[j + 1] != tr.frames[j] + 1) return kNot;
  std::vector<double> tp, yp, tq, yq;
  Samples(tr, j + 1 - static_cast<size_t>(m), j, &tp, &yp);
  Samples(tr, j + 1, j + static_cast<size_t>(m), &tq, &yq);
  // The object must be at the bottom of its fall: one still going down after the split has not
  // landed (a fragment of a blurred object, or a track that jumped, can kink mid-air). (Two
  // frames lower: one alone may be a blob the track jumped to.)
  int lower = 0;
  for (size_t k = j + 1; k < tr.frames.size() && k <= j + static_cast<size_t>(o.kink_frames); ++k)
    lower += Height(tr, k) > Height(tr, j + 1) + std::max(2.0, 0.25 * tr.box[j + 1].height);
  if (lower >= 2) return kNot;
  const Line pre = FitLine(tp, yp, tr.t_s[j]);
  const Line post = FitLine(tq, yq, tr.t_s[j]);
  // It must be coming down, at a good share of the speed seen at low fps (a split inside the
  // rest after the contact has two flat sides and would fit best of all).
  if (pre.b <= 0.3 * c.speed_px_s) return kNot;
  const double turn = pre.b - post.b;
  if (turn <= 0.3 * pre.b) return kNot;
  const double tau = Meet({pre}, {post}, tr.t_s[j]);
  if (!std::isfinite(tau)) return kNot;
  const double slack = 0.1 * (tr.t_s[j + 1] - tr.t_s[j]);
  if (tau < tr.t_s[j] - slack || tau > tr.t_s[j + 1] + slack) return kNot;
  const Kink k = KinkAt(tr, j, o.kink_frames);
  *kink = std::max(*kink, k.Ratio());
  if (k.one < o.kink_ratio * k.two) return kNot;
  return SquaredResidual(pre, tp, yp, tr.t_s[j]) + SquaredResidual(post, tq, yq, tr.t_s[j]);
}
}  // namespace

FrameLevelResult FrameLocalizer::Localize(const Sequence& seq, const Foreground& fg,
                                          const VisualCandidate& c) const {
  FrameLevelResult r;
  TrackedObject& tr = r.track;
  if (!Track(seq, fg, c, o_, &tr)) {
    r.why = "the object is not in the candidate frame at full resolution";
    return r;
  }
  if (o_.matched_heights && seq.FrameInterval() <= o_.matched_heights_max_interval_s)
    MatchedHeights(seq, &tr);
  // The split (I_e, I_s): the pair of consecutive frames between which the centroid's pre- and
  // post-contact lines meet; among several, the one whose two sides are straightest (the right
  // split leaves no post-contact frame in the pre fit, whose residual would show it).
  const int m = std::max(2, std::min(o_.fit_frames, static_cast<int>(tr.frames.size()) / 2));
  double best_cost = std::numeric_limits<double>::infinity();
  double best_kink = 0;
  for (size_t j = static_cast<size_t>(m - 1); j + static_cast<size_t>(m) < tr.frames.size(); ++j) {
    const double cost = SplitCost(tr, j, m, c, o_, &best_kink);
    if (cost < best_cost) {
      best_cost = cost;
      r.split = j;
    }
  }
  if (!std::isfinite(best_cost)) {
    r.why = StrCat(
        "no pair of frames brackets a turn of the tracked object (sharpest turn: kink ratio ",
        best_kink, ")");
    return r;
  }
  r.ok = true;
  SetBracket(&r, r.split);
  return r;
}

void SetBracket(FrameLevelResult* f, size_t split) {
  const TrackedObject& tr = f->track;
  f->split = split;
  f->frame_e = tr.frames[split];
  f->frame_s = tr.frames[split + 1];
  f->t_e_s = tr.t_s[split];
  f->t_s_s = tr.t_s[split + 1];
  f->mask_e = tr.mask[split];
  f->box_e = tr.box[split];
}

}  // namespace avd::pipeline
