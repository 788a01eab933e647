#include "libavd/pipeline/visual_events.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "libavd/core/error.h"
#include "libavd/core/parallel.h"

namespace avd::pipeline {
namespace {

struct Sample {
  double t;
  int frame;
  cv::Point2d centroid;  // full-resolution pixels
  cv::Rect box;
  double bottom;
};

struct Track {
  int id = 0;
  std::vector<Sample> s;
  cv::Point2d vel;        // px/s, full resolution
  double step_speed = 0;  // px/s, the fastest of its last three centroid steps
  int misses = 0;
};
}  // namespace

void VisualEventOptions::Check() const {
  constexpr const char* kOptions = "pipeline.visual";
  CheckOption(low_fps > 0 && max_size_px >= 16 && min_area_px >= 1, kOptions, "bad low-fps view");
  CheckOption(turn_frac > 0 && turn_frac <= 2, kOptions, "turn_frac must lie in (0, 2]");
}

VisualEventDetector::VisualEventDetector(const VisualEventOptions& options) : o_(options) {
  o_.Check();
}

namespace {
// A blob of the small view as a full-resolution track sample at time t, frame i.
Sample ToSample(const Blob& bl, double t, size_t i, double sx, double sy) {
  return {t,
          static_cast<int>(i),
          {bl.centroid.x * sx, bl.centroid.y * sy},
          cv::Rect(static_cast<int>(bl.box.x * sx), static_cast<int>(bl.box.y * sy),
                   static_cast<int>(std::ceil(bl.box.width * sx)),
                   static_cast<int>(std::ceil(bl.box.height * sy))),
          (bl.bottom_y + 0.5) * sy};
}

// The frame's blobs onto the tracks: the closest (track, blob) pairs first, each blob to the
// track whose prediction (its velocity: the flow inside the blob where there is flow, steadier
// than centroid steps) it lies nearest, within the track's gate; a blob no track takes starts
// one. A track that has stopped (an object at rest) keeps to a small gate, still_gate px: with
// the full one it would take the next object falling past it.
void Associate(const std::vector<Blob>& blobs, const cv::Mat& flow, double t, size_t i, double sx,
               double sy, double gate, double still_gate, std::vector<Track>* tracks,
               int* next_id) {
  struct Pair {
    double d;
    size_t tr, b;
  };
  std::vector<Pair> pairs;
  for (size_t k = 0; k < tracks->size(); ++k) {
    Track& tr = (*tracks)[k];
    if (tr.misses > 2) continue;
    const Sample& last = tr.s.back();
    const double dt = t - last.t;
    const cv::Point2d pred = last.centroid + tr.vel * dt;
    // Two steps of its own motion (a bounce reverses it), by its flow or its recent steps,
    // whichever is faster (the coarse flow misses a small, fast object; the step into a contact
    // is a short one).
    const double speed = std::max(cv::norm(tr.vel), tr.step_speed);
    const double g = tr.s.size() < 2 ? gate : std::clamp(2 * speed * dt, still_gate, gate);
    for (size_t b = 0; b < blobs.size(); ++b) {
      const cv::Point2d c(blobs[b].centroid.x * sx, blobs[b].centroid.y * sy);
      const double d = cv::norm(c - pred);
      if (d < g) pairs.push_back({d, k, b});
    }
  }
  std::sort(pairs.begin(), pairs.end(), [](const Pair& x, const Pair& y) {
    return x.d < y.d || (x.d == y.d && (x.tr < y.tr || (x.tr == y.tr && x.b < y.b)));
  });
  std::vector<bool> used(blobs.size(), false), fed(tracks->size(), false);
  for (const Pair& pr : pairs) {
    if (used[pr.b] || fed[pr.tr]) continue;
    used[pr.b] = fed[pr.tr] = true;
    Track& tr = (*tracks)[pr.tr];
    const Sample& last = tr.s.back();
    const Blob& bl = blobs[pr.b];
    const Sample smp = ToSample(bl, t, i, sx, sy);
    if (!flow.empty()) {
      const cv::Rect r = bl.box & cv::Rect(0, 0, flow.cols, flow.rows);
      const cv::Scalar m = cv::mean(flow(r));
      tr.vel = cv::Point2d(m[0] * sx, m[1] * sy) / (t - last.t);
    } else {
      tr.vel = (smp.centroid - last.centroid) / std::max(1e-6, t - last.t);
    }
    tr.s.push_back(smp);
    tr.step_speed = 0;
    for (size_t k = tr.s.size() - 1; k > 0 && k + 3 >= tr.s.size(); --k) {
      const double step = cv::norm(tr.s[k].centroid - tr.s[k - 1].centroid) /
                          std::max(1e-6, tr.s[k].t - tr.s[k - 1].t);
      tr.step_speed = std::max(tr.step_speed, step);
    }
    tr.misses = 0;
  }
  for (size_t k = 0; k < tracks->size(); ++k) {
    if (!fed[k] && (*tracks)[k].misses <= 2) ++(*tracks)[k].misses;
  }
  for (size_t b = 0; b < blobs.size(); ++b) {
    if (used[b]) continue;
    Track tr;
    tr.id = (*next_id)++;
    tr.s.push_back(ToSample(blobs[b], t, i, sx, sy));
    tracks->push_back(tr);
  }
}

// Turns: a local lowest point (in the image) reached moving down fast (min_speed px/s), left
// slower or upwards (losing turn_frac of the speed); in time order.
std::vector<VisualCandidate> Turns(const std::vector<Track>& tracks, double min_speed,
                                   double turn_frac) {
  std::vector<VisualCandidate> out;
  for (const Track& tr : tracks) {
    const auto& s = tr.s;
    if (s.size() < 4) continue;
    for (size_t m = 2; m + 1 < s.size(); ++m) {
      const double y = s[m].bottom;
      if (y + 0.5 < s[m - 1].bottom || y + 0.5 < s[m + 1].bottom) continue;
      const size_t a = m + 2 < s.size() ? m + 2 : m + 1;
      const double v_before = (y - s[m - 2].bottom) / (s[m].t - s[m - 2].t);
      const double v_after = (s[a].bottom - y) / (s[a].t - s[m].t);
      if (v_before < min_speed) continue;
      const double lost = v_before - v_after;
      if (lost < turn_frac * v_before) continue;
      VisualCandidate c;
      c.t_s = s[m].t;
      c.frame = s[m].frame;
      c.centroid = s[m].centroid;
      c.box = s[m].box;
      c.speed_px_s = v_before;
      c.track = tr.id;
      c.score = std::clamp(lost / (2.0 * v_before), 0.0, 1.0);
      out.push_back(c);
    }
  }
  std::sort(out.begin(), out.end(),
            [](const VisualCandidate& x, const VisualCandidate& y) { return x.t_s < y.t_s; });
  return out;
}

// One candidate per turn: the strongest within min_separation_s on the same track.
std::vector<VisualCandidate> OnePerTurn(const std::vector<VisualCandidate>& out,
                                        double min_separation_s) {
  std::vector<VisualCandidate> kept;
  for (const VisualCandidate& c : out) {
    bool merged = false;
    for (VisualCandidate& k : kept) {
      if (k.track == c.track && std::abs(k.t_s - c.t_s) < min_separation_s) {
        if (c.score > k.score) k = c;
        merged = true;
      }
    }
    if (!merged) kept.push_back(c);
  }
  return kept;
}
}  // namespace

namespace {
// One looked-at frame of the small view: its blobs and the flow into it from the look before.
struct Look {
  std::vector<Blob> blobs;
  cv::Mat gray, flow;
};
}  // namespace

// Paper §IV-A's event candidates without the learned model: blobs of the foreground tracked at
// low fps on a small view, and the turns of their tracks.
std::vector<VisualCandidate> VisualEventDetector::Detect(const Sequence& seq, const Foreground& fg,
                                                         int threads) const {
  if (seq.frames.size() < 6) return {};
  const double dt = seq.FrameInterval();
  const int step = std::max(1, static_cast<int>(std::lround(1.0 / (dt * o_.low_fps))));
  const cv::Size full = seq.frames[0].size();
  const double scale =
      std::min(1.0, static_cast<double>(o_.max_size_px) / std::max(full.width, full.height));
  const cv::Size small(std::max(8, static_cast<int>(std::lround(full.width * scale))),
                       std::max(8, static_cast<int>(std::lround(full.height * scale))));
  const double sx = static_cast<double>(full.width) / small.width,
               sy = static_cast<double>(full.height) / small.height;
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
  const size_t n = (seq.frames.size() + static_cast<size_t>(step) - 1) / static_cast<size_t>(step);
  std::vector<Look> looks(n);
  // The backgrounds in force at the looks, each made small once (they change only when something
  // comes to rest).
  std::map<const uint8_t*, cv::Mat> small_bg;
  for (size_t k = 0; k < n; ++k) {
    const cv::Mat& bg = fg.BackgroundAt(static_cast<int>(k * static_cast<size_t>(step)));
    if (!small_bg.count(bg.data)) cv::resize(bg, small_bg[bg.data], small, 0, 0, cv::INTER_AREA);
  }
  // Each look's blobs and grey image, then the flow between consecutive looks: independent of
  // the other looks, so in contiguous chunks side by side (one DIS instance per chunk).
  ParallelChunks(n, threads, [&](size_t begin, size_t end) {
    cv::Mat img, mask;
    for (size_t k = begin; k < end; ++k) {
      const size_t i = k * static_cast<size_t>(step);
      cv::resize(seq.frames[i], img, small, 0, 0, cv::INTER_AREA);
      cv::cvtColor(img, looks[k].gray, cv::COLOR_RGB2GRAY);
      const cv::Mat& bg_small = small_bg.at(fg.BackgroundAt(static_cast<int>(i)).data);
      cv::threshold(MaxChannelDiff(img, bg_small), mask, fg.options().threshold, 255,
                    cv::THRESH_BINARY);
      cv::morphologyEx(mask, mask, cv::MORPH_CLOSE, kernel);
      looks[k].blobs = Blobs(mask, o_.min_area_px);
    }
  });
  ParallelChunks(n, threads, [&](size_t begin, size_t end) {
    cv::Ptr<cv::DISOpticalFlow> dis =
        cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_ULTRAFAST);
    for (size_t k = std::max<size_t>(begin, 1); k < end; ++k)
      dis->calc(looks[k - 1].gray, looks[k].gray, looks[k].flow);
  });
  std::vector<Track> tracks;
  int next_id = 0;
  for (size_t k = 0; k < n; ++k) {
    const size_t i = k * static_cast<size_t>(step);
    Associate(looks[k].blobs, looks[k].flow, seq.pts_s[i], i, sx, sy, o_.gate_frac * full.height,
              o_.still_gate_frac * full.height, &tracks, &next_id);
  }
  return OnePerTurn(Turns(tracks, o_.min_speed_frac * full.height, o_.turn_frac),
                    o_.min_separation_s);
}

}  // namespace avd::pipeline
