#include "libavd/pipeline/contact.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"

namespace avd::pipeline {
namespace {

struct Line {
  double a = 0, b = 0;  // value = a + b (t - t_ref)
};

// Least squares line through (t - ref, y).
Line FitLine(const std::vector<double>& t, const std::vector<double>& y, double ref) {
  const size_t n = t.size();
  double st = 0, sy = 0, stt = 0, sty = 0;
  for (size_t i = 0; i < n; ++i) {
    const double x = t[i] - ref;
    st += x;
    sy += y[i];
    stt += x * x;
    sty += x * y[i];
  }
  Line l;
  const double den = n * stt - st * st;
  l.b = std::abs(den) > 1e-18 ? (n * sty - st * sy) / den : 0.0;
  l.a = (sy - l.b * st) / n;
  return l;
}

// Where a set of per-dimension pre/post lines meet best: least squares over the dimensions,
// each weighted by `weight` (empty: all alike).
double Meet(const std::vector<Line>& pre, const std::vector<Line>& post, double ref,
            const std::vector<double>& weight = {}) {
  double num = 0, den = 0;
  for (size_t d = 0; d < pre.size(); ++d) {
    const double da = pre[d].a - post[d].a, db = pre[d].b - post[d].b;
    const double w = weight.empty() ? 1.0 : weight[d];
    num += w * da * db;
    den += w * db * db;
  }
  return den > 1e-18 ? ref - num / den : std::numeric_limits<double>::quiet_NaN();
}

double SquaredResidual(const Line& l, const std::vector<double>& t, const std::vector<double>& y,
                       double ref) {
  double sum = 0;
  for (size_t i = 0; i < t.size(); ++i) sum += std::pow(y[i] - (l.a + l.b * (t[i] - ref)), 2);
  return sum;
}

// Sum of squared residuals of the least-squares parabola through (t - ref, y).
double ParabolaResidual(const std::vector<double>& t, const std::vector<double>& y, double ref) {
  cv::Mat a(static_cast<int>(t.size()), 3, CV_64F), b(static_cast<int>(t.size()), 1, CV_64F);
  for (size_t i = 0; i < t.size(); ++i) {
    const double x = (t[i] - ref) * 100.0;  // scaled to keep the system well conditioned
    a.at<double>(static_cast<int>(i), 0) = 1;
    a.at<double>(static_cast<int>(i), 1) = x;
    a.at<double>(static_cast<int>(i), 2) = x * x;
    b.at<double>(static_cast<int>(i), 0) = y[i];
  }
  cv::Mat coef;
  cv::solve(a, b, coef, cv::DECOMP_SVD);
  const cv::Mat r = a * coef - b;
  return r.dot(r);
}

// Frames per side: k at 240 fps, as many milliseconds at lower rates, at least min_k.
int KFor(const MsLevelOptions& o, double dt_s) {
  return std::max(o.min_k,
                  static_cast<int>(std::lround(o.k * (1.0 / 240.0) / std::max(dt_s, 1e-6))));
}

}  // namespace

const char* InterpName(Interp i) {
  switch (i) {
    case Interp::kFlow:
      return "flow";
    case Interp::kCenter:
      return "center";
    case Interp::kBox:
      return "bbox";
    case Interp::kNone:
      return "none";
    case Interp::kCentroid:
      return "centroid";
  }
  return "?";
}

Interp ParseInterp(const std::string& s) {
  if (s == "flow") return Interp::kFlow;
  if (s == "center") return Interp::kCenter;
  if (s == "bbox") return Interp::kBox;
  if (s == "none") return Interp::kNone;
  if (s == "centroid") return Interp::kCentroid;
  throw Error("pipeline.contact",
              StrCat("interp '", s, "' is not one of flow, center, bbox, none, centroid"),
              ErrorKind::kUsage);
}

void FrameLevelOptions::Check() const {
  CheckOption(search_s > 0 && fit_frames >= 2 && gate_frac > 0, "pipeline.frame",
              "bad frame-level options");
}

void MsLevelOptions::Check() const {
  CheckOption(k >= 2 && k <= 16 && min_k >= 2 && min_k <= k, "pipeline.ms",
              "k must lie in [2, 16] and min_k in [2, k]");
  CheckOption(dis_preset >= 0 && dis_preset <= 2, "pipeline.ms", "dis_preset must be 0, 1 or 2");
  CheckOption(track_noise_floor_px2 > 0, "pipeline.ms", "track_noise_floor_px2 must be positive");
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

ContactTimer::ContactTimer(const MsLevelOptions& options) : o_(options) { o_.Check(); }

MsLevelResult ContactTimer::Time(const Sequence& seq, const FrameLevelResult& f,
                                 Interp interp) const {
  if (interp == Interp::kNone) {
    MsLevelResult r;
    r.t_s = 0.5 * (f.t_e_s + f.t_s_s);
    return r;
  }
  if (interp == Interp::kFlow) {
    const MsLevelResult r = FromFlow(seq, f);
    if (std::isfinite(r.t_s)) return r;
  }
  return FromTrack(f, interp == Interp::kFlow ? Interp::kCentroid : interp, seq.FrameInterval());
}

MsLevelResult ContactTimer::FromTrack(const FrameLevelResult& f, Interp interp,
                                      double frame_interval_s) const {
  MsLevelResult r;
  const TrackedObject& tr = f.track;
  const size_t j = f.split;
  const size_t k = static_cast<size_t>(KFor(o_, frame_interval_s));
  auto dims = [&](size_t i) {
    if (interp == Interp::kCentroid) return std::vector<double>{tr.centroid[i].x, tr.centroid[i].y};
    const cv::Rect& b = tr.box[i];
    if (interp == Interp::kCenter)
      return std::vector<double>{b.x + 0.5 * b.width, b.y + 0.5 * b.height};
    return std::vector<double>{double(b.x), double(b.y), double(b.x + b.width),
                               double(b.y + b.height)};
  };
  const size_t lo = j + 1 >= k ? j + 1 - k : 0;
  const size_t hi = std::min(tr.frames.size() - 1, j + k);
  std::vector<std::vector<double>> values;  // per track sample in [lo, hi]
  for (size_t i = lo; i <= hi; ++i) values.push_back(dims(i));
  std::vector<Line> pre, post;
  std::vector<double> weight;
  for (size_t d = 0; d < values[0].size(); ++d) {
    std::vector<double> tp, yp, tq, yq;
    for (size_t i = lo; i <= hi; ++i) {
      (i <= j ? tp : tq).push_back(tr.t_s[i]);
      (i <= j ? yp : yq).push_back(values[i - lo][d]);
    }
    pre.push_back(FitLine(tp, yp, f.t_e_s));
    post.push_back(FitLine(tq, yq, f.t_e_s));
    // Each coordinate by the inverse of its own noise, read from how far its samples lie off its
    // two lines: the edges of a mask's box are not equally clean (a blurred or shadowed side, a
    // backdrop the mask bleeds into), and the steady ones should decide. The floor is the
    // variance of rounding to whole pixels, so that a perfect fit does not take all the weight.
    const double dof = std::max(1.0, static_cast<double>(tp.size() + tq.size()) - 4.0);
    const double var = (SquaredResidual(pre.back(), tp, yp, f.t_e_s) +
                        SquaredResidual(post.back(), tq, yq, f.t_e_s)) /
                       dof;
    weight.push_back(1.0 / (var + o_.track_noise_floor_px2));
  }
  double tau =
      Meet(pre, post, f.t_e_s, o_.weigh_track_coordinates ? weight : std::vector<double>{});
  if (!std::isfinite(tau)) tau = 0.5 * (f.t_e_s + f.t_s_s);
  r.clamped = tau < f.t_e_s || tau > f.t_s_s;
  r.t_s = std::clamp(tau, f.t_e_s, f.t_s_s);
  return r;
}

MsLevelResult ContactTimer::FromFlow(const Sequence& seq, const FrameLevelResult& f) const {
  MsLevelResult r;
  r.t_s = std::numeric_limits<double>::quiet_NaN();
  const int n = static_cast<int>(seq.frames.size());
  const cv::Rect whole(0, 0, seq.frames[0].cols, seq.frames[0].rows);
  // Flow on the object's neighbourhood only: from I_e to each of k frames before and k after,
  // each from the anchor frame, never chained (§IV-C).
  // The clip's mean frame step, not this bracket's: at 240 fps in 1/600 ticks brackets alternate
  // 3.33 and 5.00 ms, which would make k 5 or 3.
  const int k = KFor(o_, seq.FrameInterval());
  // The object's boxes over the frames used (at low fps it moves far between them), grown.
  const TrackedObject& tr = f.track;
  cv::Rect b = f.box_e;
  std::map<int, cv::Point2d> shift;  // track displacement from I_e, the flow's first guess
  for (size_t i = 0; i < tr.frames.size(); ++i) {
    if (tr.frames[i] > f.frame_e - k && tr.frames[i] < f.frame_s + k) {
      b |= tr.box[i];
      shift[tr.frames[i]] = tr.centroid[i] - tr.centroid[f.split];
    }
  }
  const int mx = static_cast<int>(std::ceil(f.box_e.width * o_.roi_margin)) + 8,
            my = static_cast<int>(std::ceil(f.box_e.height * o_.roi_margin)) + 8;
  const cv::Rect roi = cv::Rect(b.x - mx, b.y - my, b.width + 2 * mx, b.height + 2 * my) & whole;
  if (roi.width < 16 || roi.height < 16) return r;
  auto gray = [&](int i) {
    cv::Mat g;
    cv::cvtColor(seq.frames[static_cast<size_t>(i)](roi), g, cv::COLOR_RGB2GRAY);
    return g;
  };
  const cv::Mat anchor = gray(f.frame_e);
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(o_.dis_preset);
  std::vector<int> pre_frames, post_frames;
  for (int i = f.frame_e - k + 1; i < f.frame_e; ++i) {
    if (i >= 0) pre_frames.push_back(i);
  }
  for (int i = f.frame_s; i < f.frame_s + k && i < n; ++i) post_frames.push_back(i);
  if (pre_frames.empty() || post_frames.size() < 2) return r;
  // Each flow from the anchor. At low fps the object moves tens of pixels between frames, more
  // than DIS searches: the target frame is first moved back by the tracked displacement, and the
  // flow to it is the residual plus that displacement.
  auto flow_to = [&](int i) {
    cv::Mat fl, target = gray(i);
    const auto it = shift.find(i);
    const bool moved = it != shift.end() && cv::norm(it->second) > 2.0;
    if (moved) {
      const cv::Matx23d back(1, 0, -it->second.x, 0, 1, -it->second.y);
      cv::warpAffine(target, target, back, target.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    }
    dis->calc(anchor, target, fl);
    if (moved) fl += cv::Scalar(it->second.x, it->second.y);
    return fl;
  };
  std::vector<cv::Mat> pre_flow, post_flow;
  for (int i : pre_frames) pre_flow.push_back(flow_to(i));
  for (int i : post_frames) post_flow.push_back(flow_to(i));
  const cv::Mat mask = f.mask_e(roi);
  const double t_e = f.t_e_s;
  std::vector<double> tp, tq;
  for (int i : pre_frames) tp.push_back(seq.pts_s[static_cast<size_t>(i)]);
  tp.push_back(t_e);
  for (int i : post_frames) tq.push_back(seq.pts_s[static_cast<size_t>(i)]);
  std::vector<std::pair<double, double>> votes;  // per-pixel meeting time, weight
  std::vector<double> xs(tp.size()), ys(tp.size()), xq(tq.size()), yq(tq.size());
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* mrow = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (!mrow[x]) continue;
      for (size_t q = 0; q < pre_flow.size(); ++q) {
        const cv::Vec2f d = pre_flow[q].at<cv::Vec2f>(y, x);
        xs[q] = d[0];
        ys[q] = d[1];
      }
      xs.back() = 0;  // I_e itself: no displacement
      ys.back() = 0;
      for (size_t q = 0; q < post_flow.size(); ++q) {
        const cv::Vec2f d = post_flow[q].at<cv::Vec2f>(y, x);
        xq[q] = d[0];
        yq[q] = d[1];
      }
      const std::vector<Line> pre = {FitLine(tp, xs, t_e), FitLine(tp, ys, t_e)};
      const std::vector<Line> post = {FitLine(tq, xq, t_e), FitLine(tq, yq, t_e)};
      // Pixels whose motion does not change at the contact say nothing about when it was.
      const double change =
          std::hypot(pre[0].b - post[0].b, pre[1].b - post[1].b) * (tq.back() - tp.front());
      if (change < o_.min_flow_change_px) continue;
      const double tau = Meet(pre, post, t_e);
      if (!std::isfinite(tau)) continue;
      votes.emplace_back(tau, change);
    }
  }
  if (votes.size() < 4) return r;
  const double tau = WeightedMedian(votes);
  std::vector<double> dev;
  dev.reserve(votes.size());
  for (const auto& [t, w] : votes) dev.push_back(std::abs(t - tau));
  r.pixels = static_cast<int>(votes.size());
  r.spread_s = UpperMedian(dev);
  r.clamped = tau < f.t_e_s || tau > f.t_s_s;
  r.t_s = std::clamp(tau, f.t_e_s, f.t_s_s);
  return r;
}

}  // namespace avd::pipeline
