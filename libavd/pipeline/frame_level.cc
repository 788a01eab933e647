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
}

FrameLocalizer::FrameLocalizer(const FrameLevelOptions& options) : o_(options) { o_.Check(); }

FrameLevelResult FrameLocalizer::Localize(const Sequence& seq, const Foreground& fg,
                                          const VisualCandidate& c) const {
  FrameLevelResult r;
  const int n = static_cast<int>(seq.frames.size());
  const double dt = seq.FrameInterval();
  const double search = std::max(o_.search_s, 3.5 * dt);
  // Track the object outwards from the candidate frame, nearest blob to nearest blob.
  const double gate = std::max(o_.gate_frac * seq.frames[0].rows, 12.0);
  struct Obs {
    int frame = 0;
    Blob blob;
    cv::Mat mask;
  };
  std::vector<Obs> fwd, bwd;
  // The nearest blob of a similar size (a fragment or a speck next to the object would jump the
  // track), else the nearest.
  auto observe = [&](int i, const cv::Point2d& near, int near_area, Obs* o) {
    cv::Mat labels;
    const cv::Mat m = fg.Mask(seq.frames[static_cast<size_t>(i)]);
    const std::vector<Blob> blobs = Blobs(m, o_.min_area_px, &labels);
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
  };
  Obs start;
  if (!observe(c.frame, c.centroid, 0, &start)) {
    r.why = "the object is not in the candidate frame at full resolution";
    return r;
  }
  fwd.push_back(start);
  for (int i = c.frame + 1; i < n && seq.pts_s[static_cast<size_t>(i)] <= c.t_s + search; ++i) {
    Obs o;
    if (!observe(i, fwd.back().blob.centroid, fwd.back().blob.area, &o)) break;
    fwd.push_back(o);
  }
  for (int i = c.frame - 1; i >= 0 && seq.pts_s[static_cast<size_t>(i)] >= c.t_s - search; --i) {
    Obs o;
    const Obs& last = bwd.empty() ? start : bwd.back();
    if (!observe(i, last.blob.centroid, last.blob.area, &o)) break;
    bwd.push_back(o);
  }
  std::vector<Obs> all(bwd.rbegin(), bwd.rend());
  all.insert(all.end(), fwd.begin(), fwd.end());
  TrackedObject& tr = r.track;
  // A frame where only a fragment was found (the object lost in the background for a frame)
  // is a gap, not a sample.
  std::vector<int> areas;
  areas.reserve(all.size());
  for (const Obs& o : all) areas.push_back(o.blob.area);
  const int median_area = UpperMedian(areas);
  for (const Obs& o : all) {
    if (3 * o.blob.area < median_area) continue;
    tr.frames.push_back(o.frame);
    tr.t_s.push_back(seq.pts_s[static_cast<size_t>(o.frame)]);
    tr.centroid.push_back(o.blob.centroid);
    tr.box.push_back(o.blob.box);
    tr.mask.push_back(o.mask);
  }
  // The split (I_e, I_s): the pair of consecutive frames between which the centroid's pre- and
  // post-contact lines meet; among several, the one whose two sides are straightest (the right
  // split leaves no post-contact frame in the pre fit, whose residual would show it).
  const int m = std::max(2, std::min(o_.fit_frames, static_cast<int>(tr.frames.size()) / 2));
  double best_cost = std::numeric_limits<double>::infinity();
  double best_kink = 0;
  for (size_t j = static_cast<size_t>(m - 1); j + static_cast<size_t>(m) < tr.frames.size(); ++j) {
    if (tr.frames[j + 1] != tr.frames[j] + 1) continue;
    std::vector<double> tp, yp, tq, yq;
    for (size_t k = j + 1 - static_cast<size_t>(m); k <= j; ++k) {
      tp.push_back(tr.t_s[k]);
      yp.push_back(tr.centroid[k].y);
    }
    for (size_t k = j + 1; k <= j + static_cast<size_t>(m); ++k) {
      tq.push_back(tr.t_s[k]);
      yq.push_back(tr.centroid[k].y);
    }
    // The object must be at the bottom of its fall: one still going down after the split has
    // not landed (a fragment of a blurred object, or a track that jumped, can kink mid-air).
    // (Two frames lower: one alone may be a blob the track jumped to.)
    int lower = 0;
    for (size_t k = j + 1; k < tr.frames.size() && k <= j + static_cast<size_t>(o_.kink_frames);
         ++k) {
      lower += tr.centroid[k].y > tr.centroid[j + 1].y + std::max(2.0, 0.25 * tr.box[j + 1].height);
    }
    if (lower >= 2) continue;
    const Line pre = FitLine(tp, yp, tr.t_s[j]);
    const Line post = FitLine(tq, yq, tr.t_s[j]);
    // It must be coming down, at a good share of the speed seen at low fps (a split inside the
    // rest after the contact has two flat sides and would fit best of all).
    if (pre.b <= 0.3 * c.speed_px_s) continue;
    const double turn = pre.b - post.b;
    if (turn <= 0.3 * pre.b) continue;
    const double tau = Meet({pre}, {post}, tr.t_s[j]);
    if (!std::isfinite(tau)) continue;
    const double slack = 0.1 * (tr.t_s[j + 1] - tr.t_s[j]);
    if (tau < tr.t_s[j] - slack || tau > tr.t_s[j + 1] + slack) continue;
    const double cost =
        SquaredResidual(pre, tp, yp, tr.t_s[j]) + SquaredResidual(post, tq, yq, tr.t_s[j]);
    // A collision is a kink: over a longer span, two parabolas (one per side) fit far better
    // than one smooth parabola through both (a swaying branch turns smoothly; gravity bends a
    // flight smoothly).
    {
      const size_t mk = static_cast<size_t>(o_.kink_frames);
      std::vector<double> ka, kya, kb, kyb;
      for (size_t k = j + 1 >= mk ? j + 1 - mk : 0; k <= j; ++k) {
        ka.push_back(tr.t_s[k]);
        kya.push_back(tr.centroid[k].y);
      }
      for (size_t k = j + 1; k <= std::min(tr.frames.size() - 1, j + mk); ++k) {
        kb.push_back(tr.t_s[k]);
        kyb.push_back(tr.centroid[k].y);
      }
      const double two = (ka.size() >= 3 ? ParabolaResidual(ka, kya, tr.t_s[j]) : 0.0) +
                         (kb.size() >= 3 ? ParabolaResidual(kb, kyb, tr.t_s[j]) : 0.0);
      ka.insert(ka.end(), kb.begin(), kb.end());
      kya.insert(kya.end(), kyb.begin(), kyb.end());
      const double one = ParabolaResidual(ka, kya, tr.t_s[j]);
      const double noise = 0.3 * 0.3 * static_cast<double>(ka.size());  // centroid noise, px²
      best_kink = std::max(best_kink, one / (two + noise));
      if (one < o_.kink_ratio * (two + noise)) continue;
    }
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
  r.frame_e = tr.frames[r.split];
  r.frame_s = tr.frames[r.split + 1];
  r.t_e_s = tr.t_s[r.split];
  r.t_s_s = tr.t_s[r.split + 1];
  r.mask_e = tr.mask[r.split];
  r.box_e = tr.box[r.split];
  return r;
}

}  // namespace avd::pipeline
