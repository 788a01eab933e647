// Ms level (paper §IV-C): the contact time between I_e and I_s, where the pre- and
// post-collision motions, extrapolated, meet (per-pixel flow, or the track's centre or box).
#include "libavd/pipeline/contact.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libavd/core/error.h"
#include "libavd/core/stats.h"
#include "libavd/pipeline/motion_fit.h"

namespace avd::pipeline {
using fit::FitLine;
using fit::Line;
using fit::Meet;
using fit::MeetCurved;
using fit::PreCurvature;
using fit::SharedCurvature;
using fit::SquaredResidual;
namespace {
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

void MsLevelOptions::Check() const {
  CheckOption(k >= 2 && k <= 16 && min_k >= 2 && min_k <= k, "pipeline.ms",
              "k must lie in [2, 16] and min_k in [2, k]");
  CheckOption(dis_preset >= 0 && dis_preset <= 2, "pipeline.ms", "dis_preset must be 0, 1 or 2");
  CheckOption(track_noise_floor_px2 > 0, "pipeline.ms", "track_noise_floor_px2 must be positive");
  CheckOption(gravity_min_interval_s >= 0 && gravity_max_rms_px > 0 && track_min_interval_s >= 0,
              "pipeline.ms",
              "gravity_min_interval_s and track_min_interval_s must be >= 0, "
              "gravity_max_rms_px > 0");
}

ContactTimer::ContactTimer(const MsLevelOptions& options) : o_(options) { o_.Check(); }

// The image acceleration of the tracked centroid's y over the whole track, the same on both sides
// of the contact (px/s^2, down positive; 0 when off, not measurable, or pointing up).
double ContactTimer::Gravity(const FrameLevelResult& f, double frame_interval_s, bool* after,
                             double* fit_rms_px) const {
  *after = true;
  if (!o_.gravity || frame_interval_s < o_.gravity_min_interval_s) return 0.0;
  const TrackedObject& tr = f.track;
  std::vector<double> tp, yp, tq, yq;
  for (size_t i = 0; i < tr.frames.size(); ++i) {
    (i <= f.split ? tp : tq).push_back(tr.t_s[i]);
    (i <= f.split ? yp : yq).push_back(tr.centroid[i].y);
  }
  double rms_px = 0;
  double c = SharedCurvature(tp, yp, tq, yq, f.t_e_s, &rms_px);
  // Or a free flight before and none after (the object at rest or sliding: a last contact): the
  // reading that fits better, its curvature then only before the contact.
  double rest_rms = 0;
  const double c_rest = PreCurvature(tp, yp, tq, yq, f.t_e_s, &rest_rms);
  if (std::isfinite(c_rest) && (!std::isfinite(c) || rest_rms < rms_px)) {
    c = c_rest;
    rms_px = rest_rms;
    *after = false;
  }
  if (fit_rms_px) *fit_rms_px = rms_px;
  // Off when neither reading holds the track to its noise (a roll, the next bounce in the span, a
  // wrong split).
  if (!(rms_px <= o_.gravity_max_rms_px)) return 0.0;
  return std::isfinite(c) && c > 0 ? c : 0.0;
}

MsLevelResult ContactTimer::Time(const Sequence& seq, const FrameLevelResult& f,
                                 Interp interp) const {
  if (interp == Interp::kNone) {
    MsLevelResult r;
    r.t_s = 0.5 * (f.t_e_s + f.t_s_s);
    return r;
  }
  const Interp track_interp = interp == Interp::kFlow ? Interp::kCentroid : interp;
  // The flow's time, except at low fps (MsLevelOptions::track_min_interval_s) or where it has
  // none: there the track's.
  if (interp == Interp::kFlow && seq.FrameInterval() < o_.track_min_interval_s) {
    const MsLevelResult r = FromFlow(seq, f);
    if (std::isfinite(r.t_s)) return r;
  }
  return FromTrack(f, track_interp, seq.FrameInterval());
}

FrameLevelResult ContactTimer::Rebracket(const Sequence& seq, const FrameLevelResult& f) const {
  const double dt_s = seq.FrameInterval();
  if (!f.ok || dt_s < o_.track_min_interval_s) return f;
  const TrackedObject& tr = f.track;
  const long k = KFor(o_, dt_s);
  // The bracket with I_e at track sample j: k samples a side in the track, the pair next to each
  // other (no gap between them).
  auto at = [&](long j, FrameLevelResult* g) {
    if (j + 1 < k || j + k >= static_cast<long>(tr.frames.size())) return false;
    const auto ju = static_cast<size_t>(j);
    if (tr.frames[ju + 1] != tr.frames[ju] + 1 || tr.mask[ju].empty()) return false;
    *g = f;
    SetBracket(g, ju);
    return true;
  };
  const long split = static_cast<long>(f.split);
  FrameLevelResult g;
  const MsLevelResult here = FromTrack(f, Interp::kCentroid, dt_s);
  if (here.clamped) {
    const long j = split + (here.t_s <= f.t_e_s ? -1 : 1);
    return at(j, &g) && !FromTrack(g, Interp::kCentroid, dt_s).clamped ? g : f;
  }
  // Inside its bracket, but the whole track's flight (gravity's two readings) fits a neighbouring
  // split at least twice as well, whose lines meet inside that bracket: the lowest sample was on
  // the other side of the contact (an object at rest in I_e already).
  auto fit_rms = [&](const FrameLevelResult& h) {
    bool after = true;
    double rms = std::numeric_limits<double>::infinity();
    Gravity(h, dt_s, &after, &rms);
    return std::isfinite(rms) ? rms : std::numeric_limits<double>::infinity();
  };
  const double rms_here = fit_rms(f);
  double best = 0.5 * rms_here;
  FrameLevelResult out = f;
  for (const long d : {-1L, 1L}) {
    if (!at(split + d, &g)) continue;
    const double rms = fit_rms(g);
    if (rms < best && !FromTrack(g, Interp::kCentroid, dt_s).clamped) {
      best = rms;
      out = g;
    }
  }
  return out;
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
  // The fall's curvature out of the vertical coordinates (odd dimensions: y, or top and bottom).
  r.gravity_px_s2 = Gravity(f, frame_interval_s, &r.gravity_after);
  std::vector<std::vector<double>> values;  // per track sample in [lo, hi]
  for (size_t i = lo; i <= hi; ++i) {
    values.push_back(dims(i));
    const double u = tr.t_s[i] - f.t_e_s;
    const double c = i <= j || r.gravity_after ? r.gravity_px_s2 : 0.0;
    for (size_t d = 1; d < values.back().size(); d += 2) values.back()[d] -= c * u * u;
  }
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
  // A resting end: the pre side keeps its curvature, and the meeting is the curve's with the line.
  std::vector<double> curve(pre.size(), 0.0);
  for (size_t d = 1; d < curve.size() && !r.gravity_after; d += 2) curve[d] = r.gravity_px_s2;
  double tau = MeetCurved(pre, curve, post, f.t_e_s,
                          o_.weigh_track_coordinates ? weight : std::vector<double>{});
  if (!std::isfinite(tau)) tau = 0.5 * (f.t_e_s + f.t_s_s);
  r.clamped = tau < f.t_e_s || tau > f.t_s_s;
  r.t_s = std::clamp(tau, f.t_e_s, f.t_s_s);
  return r;
}

namespace {
// The object's neighbourhood over the frames used (at low fps it moves far between them): its
// boxes there, grown by roi_margin; `shift` gets the track's displacement from I_e per frame, the
// flow's first guess. Empty when too small to hold a flow.
cv::Rect ObjectRoi(const Sequence& seq, const FrameLevelResult& f, int k, double roi_margin,
                   std::map<int, cv::Point2d>* shift) {
  const TrackedObject& tr = f.track;
  cv::Rect b = f.box_e;
  for (size_t i = 0; i < tr.frames.size(); ++i) {
    if (tr.frames[i] > f.frame_e - k && tr.frames[i] < f.frame_s + k) {
      b |= tr.box[i];
      (*shift)[tr.frames[i]] = tr.centroid[i] - tr.centroid[f.split];
    }
  }
  const int mx = static_cast<int>(std::ceil(f.box_e.width * roi_margin)) + 8,
            my = static_cast<int>(std::ceil(f.box_e.height * roi_margin)) + 8;
  const cv::Rect whole(0, 0, seq.frames[0].cols, seq.frames[0].rows);
  const cv::Rect roi = cv::Rect(b.x - mx, b.y - my, b.width + 2 * mx, b.height + 2 * my) & whole;
  return roi.width < 16 || roi.height < 16 ? cv::Rect() : roi;
}

// Per pixel of the mask at I_e: the time its pre- and post-contact motion lines meet, weighted by
// how much its motion changes there (pixels whose motion does not change at the contact say
// nothing about when it was). `tp` ends with t_e, whose displacement is zero.
std::vector<std::pair<double, double>> PixelVotes(const cv::Mat& mask,
                                                  const std::vector<cv::Mat>& pre_flow,
                                                  const std::vector<cv::Mat>& post_flow,
                                                  const std::vector<double>& tp,
                                                  const std::vector<double>& tq, double t_e,
                                                  double min_change_px, double gravity_px_s2,
                                                  bool gravity_after) {
  std::vector<std::pair<double, double>> votes;
  // A bounce: the curvature comes off both sides and cancels in the meeting. A rest: off the pre
  // side only, whose parabola then meets the post line.
  const double after_px_s2 = gravity_after ? gravity_px_s2 : 0.0;
  const std::vector<double> curve = {0.0, gravity_after ? 0.0 : gravity_px_s2};
  std::vector<double> xs(tp.size()), ys(tp.size()), xq(tq.size()), yq(tq.size());
  for (int y = 0; y < mask.rows; ++y) {
    const uint8_t* mrow = mask.ptr<uint8_t>(y);
    for (int x = 0; x < mask.cols; ++x) {
      if (!mrow[x]) continue;
      for (size_t q = 0; q < pre_flow.size(); ++q) {
        const cv::Vec2f d = pre_flow[q].at<cv::Vec2f>(y, x);
        xs[q] = d[0];
        ys[q] = d[1] - gravity_px_s2 * (tp[q] - t_e) * (tp[q] - t_e);
      }
      xs.back() = 0;  // I_e itself: no displacement
      ys.back() = 0;
      for (size_t q = 0; q < post_flow.size(); ++q) {
        const cv::Vec2f d = post_flow[q].at<cv::Vec2f>(y, x);
        xq[q] = d[0];
        yq[q] = d[1] - after_px_s2 * (tq[q] - t_e) * (tq[q] - t_e);
      }
      const std::vector<Line> pre = {FitLine(tp, xs, t_e), FitLine(tp, ys, t_e)};
      const std::vector<Line> post = {FitLine(tq, xq, t_e), FitLine(tq, yq, t_e)};
      const double change =
          std::hypot(pre[0].b - post[0].b, pre[1].b - post[1].b) * (tq.back() - tp.front());
      if (change < min_change_px) continue;
      const double tau = curve[1] == 0 ? Meet(pre, post, t_e) : MeetCurved(pre, curve, post, t_e);
      if (!std::isfinite(tau)) continue;
      votes.emplace_back(tau, change);
    }
  }
  return votes;
}
}  // namespace

MsLevelResult ContactTimer::FromFlow(const Sequence& seq, const FrameLevelResult& f) const {
  MsLevelResult r;
  r.t_s = std::numeric_limits<double>::quiet_NaN();
  const int n = static_cast<int>(seq.frames.size());
  // Flow on the object's neighbourhood only: from I_e to each of k frames before and k after,
  // each from the anchor frame, never chained (§IV-C).
  // The clip's mean frame step, not this bracket's: at 240 fps in 1/600 ticks brackets alternate
  // 3.33 and 5.00 ms, which would make k 5 or 3.
  const int k = KFor(o_, seq.FrameInterval());
  std::map<int, cv::Point2d> shift;
  const cv::Rect roi = ObjectRoi(seq, f, k, o_.roi_margin, &shift);
  if (roi.empty()) return r;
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
  r.gravity_px_s2 = Gravity(f, seq.FrameInterval(), &r.gravity_after);
  std::vector<double> tp, tq;
  for (int i : pre_frames) tp.push_back(seq.pts_s[static_cast<size_t>(i)]);
  tp.push_back(f.t_e_s);
  for (int i : post_frames) tq.push_back(seq.pts_s[static_cast<size_t>(i)]);
  const std::vector<std::pair<double, double>> votes =
      PixelVotes(f.mask_e(roi), pre_flow, post_flow, tp, tq, f.t_e_s, o_.min_flow_change_px,
                 r.gravity_px_s2, r.gravity_after);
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
